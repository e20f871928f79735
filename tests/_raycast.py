"""The rasteriser's independent oracle: trimesh ray casts through the pixel centres of the same triangles."""
import numpy as np
import trimesh
from trimesh.ray.ray_triangle import RayMeshIntersector

from hierusd.geometry.camera import window
from hierusd.raster import render

W, H = 96, 72


def pixel_rays(camera, width, height):
    """World-space rays through every pixel centre (row 0 at the top)."""
    (l, b), (r, t) = window(camera, width / height)
    xs = l + (np.arange(width) + 0.5) / width * (r - l)
    ys = t - (np.arange(height) + 0.5) / height * (t - b)
    X, Y = np.meshgrid(xs, ys)
    R, o = camera.to_world[:3, :3], camera.to_world[:3, 3]
    if camera.projection == "perspective":
        d = np.stack([X, Y, -np.ones_like(X)], -1).reshape(-1, 3) @ R.T
        org = np.broadcast_to(o, d.shape).copy()
    else:
        org = np.stack([X, Y, np.zeros_like(X)], -1).reshape(-1, 3) @ R.T + o
        d = np.broadcast_to(-R[:, 2], org.shape).copy()
    return org, d


def world_mesh(drawlist):
    """All batches with their instances applied (fine for a test oracle)."""
    verts, faces, off = [], [], 0
    for b in drawlist.batches:
        p = np.c_[b.points.astype(np.float64), np.ones(len(b.points))]
        for M in b.instances:
            verts.append((p @ M.T)[:, :3])
            faces.append(b.triangles + off)
            off += len(b.points)
    return trimesh.Trimesh(np.concatenate(verts), np.concatenate(faces), process=False)


def raycast_depth(drawlist, camera, width, height):
    """Planar view depth of the nearest hit inside [near, far] per pixel centre (inf = miss)."""
    mesh = world_mesh(drawlist)
    org, d = pixel_rays(camera, width, height)
    loc, iray, _ = RayMeshIntersector(mesh).intersects_location(org, d, multiple_hits=True)
    view = camera.view
    z = -(loc @ view[2, :3] + view[2, 3])
    ok = (z >= camera.near) & (z <= camera.far)
    depth = np.full(width * height, np.inf)
    np.minimum.at(depth, iray[ok], z[ok])
    return depth.reshape(height, width)


def check_against_raycast(dl, cam, width=W, height=H, **kw):
    f = render(dl, cam, width, height, **kw)
    ref = raycast_depth(dl, cam, width, height)
    hit_r, hit_o = f.prim_id >= 0, np.isfinite(ref)
    agree = (hit_r == hit_o).mean()
    both = hit_r & hit_o
    rel = np.abs(f.depth[both] - ref[both]) / ref[both]
    assert np.isfinite(f.depth[hit_r]).all() and np.isinf(f.depth[~hit_r]).all()
    assert agree >= 0.995, f"coverage agreement {agree:.4f}"
    assert both.sum() > 0.05 * width * height, "test scene covers too little"
    assert rel.max() <= 1e-3, f"depth rel error {rel.max():.2e}"
    return f, ref
