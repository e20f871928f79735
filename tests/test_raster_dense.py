"""
Dense meshes against the ray-cast oracle: triangles from sub-pixel to a few pixels.

The fast paths of the rasteriser for such meshes (setup shrinking small boxes to the
pixel centres they cover, rejecting the rest before binning) must not lose or add a
pixel: coverage and depth against trimesh ray casts, as in test_raster.
"""
import numpy as np
import trimesh

from hierusd.geometry.camera import frame_bounds
from hierusd.geometry.drawlist import DrawList, MeshBatch
from hierusd.geometry.xforms import rotate_x, translate

from _raycast import check_against_raycast


def test_subpixel_icosphere_matches_raycast():
    # 5k triangles on a ~55 px disc: most are smaller than a pixel
    s = trimesh.creation.icosphere(4)
    dl = DrawList([MeshBatch(points=s.vertices, triangles=s.faces, normals=s.vertex_normals,
                             instances=np.eye(4)[None])])
    cam = frame_bounds(dl.computed_bounds(), "Y", 30, 20, aspect=1.0)
    f, ref = check_against_raycast(dl, cam, 64, 64)
    assert np.isfinite(ref).sum() > 0.2 * 64 * 64


def test_small_triangle_instances_match_raycast():
    # tori of 1-4 px triangles, overlapping in depth, some instances mirrored
    t = trimesh.creation.torus(major_radius=1.0, minor_radius=0.35, major_sections=24, minor_sections=16)
    mats = []
    for i in range(12):
        m = translate(((i % 4) * 2.2 - 3.3, (i // 4) * 2.2 - 2.2, -0.7 * (i % 3))) @ rotate_x(25.0 * i)
        if i % 5 == 0:
            m = m @ np.diag([-1.0, 1, 1, 1])
        mats.append(m)
    dl = DrawList([MeshBatch(points=t.vertices, triangles=t.faces, instances=np.array(mats))])
    cam = frame_bounds(dl.computed_bounds(), "Y", 30, 20, aspect=96 / 72)
    check_against_raycast(dl, cam, 96, 72, shading="flat")
