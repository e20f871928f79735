"""Mesh files' looks reach the render: a glTF written by trimesh (a base-colour texture, vertex colours) and an
OBJ with an MTL map_Kd, converted as symbols and drawn; the albedo AOV against an oracle that reads the same
files with trimesh and PIL, ray casts the pixel centres and looks the texture up by nearest texel."""
import numpy as np
import trimesh
from PIL import Image
from trimesh.ray.ray_triangle import RayMeshIntersector

from hierusd import convert_table, extract_scene, frame_bounds, open_stage, rasterize
from hierusd.images.srgb import srgb_decode, srgb_encode

from _raycast import pixel_rays

W = H = 96


def _card_image():
    """2 x 2 blocks of 32 x 32 texels, each its own colour, magnified on screen: bilinear filtering differs from
    the nearest texel only within a texel of the block edges."""
    rng = np.random.default_rng(11)
    colours = (rng.random((2, 2, 3)) * 200 + 30).astype(np.uint8)
    return Image.fromarray(np.kron(colours, np.ones((32, 32, 1), np.uint8)))


def _quad():
    v = np.array([[-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [1.0, 1.0, 0.0], [-1.0, 1.0, 0.0]])
    return v, np.array([[0, 1, 2], [0, 2, 3]]), np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])


def _render(tmp_path, source):
    (tmp_path / "s.csv").write_text(f"symbol,kind,source\n1,mesh,{source}\n")
    (tmp_path / "rows.csv").write_text("symbol,sx,sy,sz,ux,uy,uz,dx,dy,dz\n1,1,1,1,0,0,0,0,0,0\n")
    out = tmp_path / "out" / "scene.usda"
    convert_table(tmp_path / "rows.csv", out, symbols=tmp_path / "s.csv")
    dl = extract_scene(open_stage(out))
    cam = frame_bounds(dl.computed_bounds(), "Y", 0.0, 0.0, aspect=1.0)  # from +Z, facing the quad
    return rasterize(dl, cam, W, H, aovs=("albedo",)), cam


def _oracle_hits(mesh, cam):
    """(pixel index, triangle, barycentrics) of the nearest hit of every pixel centre's ray."""
    org, d = pixel_rays(cam, W, H)
    tri, ray, loc = RayMeshIntersector(mesh).intersects_id(org, d, multiple_hits=False, return_locations=True)
    bary = trimesh.triangles.points_to_barycentric(mesh.triangles[tri], loc)
    return ray, tri, bary


def _texel(img: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Nearest texel of `uv` (OpenGL convention: (0, 0) is the bottom-left, row 0 of `img` the top)."""
    h, w = img.shape[:2]
    x = np.clip(np.floor(uv[:, 0] * w).astype(int), 0, w - 1)
    y = np.clip(np.floor((1.0 - uv[:, 1]) * h).astype(int), 0, h - 1)
    return img[y, x]


def _inside_blocks(st, texels=64, edges=(0.0, 0.5, 1.0)):
    """Pixels whose st is more than a texel from a block edge or the texture's border, where bilinear
    filtering (and the wrap mode, repeat by both formats' defaults) mixes neighbouring texels."""
    d = np.min(np.abs(st[:, :, None] - np.asarray(edges)[None, None, :]), axis=2)
    return (d > 1.0 / texels).all(axis=1)


def _agree(got_linear, want_linear, share):
    got8 = np.round(srgb_encode(np.clip(got_linear, 0, 1)) * 255)
    want8 = np.round(srgb_encode(np.clip(want_linear, 0, 1)) * 255)
    ok = np.abs(got8 - want8).max(axis=1) <= 2
    assert ok.mean() >= share, f"{ok.mean():.3f} of {len(ok)} pixels within 2/255"


def test_gltf_texture_and_vertex_colours_reach_the_render(tmp_path):
    img = _card_image()
    v, f, uv = _quad()
    factor = np.array([0.9, 0.8, 0.7])
    card = trimesh.Trimesh(v, f, process=False, visual=trimesh.visual.TextureVisuals(
        uv=uv, material=trimesh.visual.material.PBRMaterial(baseColorTexture=img,
                                                            baseColorFactor=[*factor, 1.0], metallicFactor=0.0)))
    box = trimesh.creation.box((0.6, 0.6, 0.6))
    box.apply_translation((0.0, 0.0, 0.5))  # in front of the card's centre, towards the camera
    rng = np.random.default_rng(5)
    box.visual.vertex_colors = np.c_[(rng.random((len(box.vertices), 3)) * 255).astype(np.uint8),
                                     np.full(len(box.vertices), 255, np.uint8)]
    scene = trimesh.Scene()
    scene.add_geometry(card, node_name="card", geom_name="card")
    scene.add_geometry(box, node_name="box", geom_name="box")
    scene.export(tmp_path / "looks.glb")

    frame, cam = _render(tmp_path, "looks.glb")
    ref = trimesh.load(tmp_path / "looks.glb", process=False, force="scene")  # an independent reading of the file
    card_r, box_r = ref.geometry["card"], ref.geometry["box"]
    meshes = [card_r, box_r]
    both = trimesh.util.concatenate([trimesh.Trimesh(m.vertices, m.faces, process=False) for m in meshes])
    ray, tri, bary = _oracle_hits(both, cam)
    albedo = np.asarray(frame.albedo).reshape(-1, 3)
    on_card = tri < len(card_r.faces)
    assert on_card.sum() > 0.2 * W * H and (~on_card).sum() > 0.03 * W * H, "the view misses the test objects"
    # the card: texture (sRGB, decoded) x the base colour factor, nearest texel of the interpolated uv
    t = tri[on_card]
    st = np.einsum("ij,ijk->ik", bary[on_card], card_r.visual.uv[card_r.faces[t]])
    texels = srgb_decode(_texel(np.asarray(img), st)[:, :3].astype(np.uint8))
    inside = _inside_blocks(st)
    assert inside.mean() > 0.8
    _agree(albedo[ray[on_card]][inside], (texels * factor)[inside], 0.99)
    # the box: COLOR_0 (linear by the glTF spec, normalised 8-bit) interpolated over each triangle
    t = tri[~on_card] - len(card_r.faces)
    vc = box_r.visual.vertex_colors[:, :3].astype(np.float64) / 255.0
    want = np.einsum("ij,ijk->ik", bary[~on_card], vc[box_r.faces[t]])
    _agree(albedo[ray[~on_card]], want, 0.99)


def test_obj_mtl_texture_reaches_the_render(tmp_path):
    _card_image().save(tmp_path / "card.png")
    (tmp_path / "card.mtl").write_text("newmtl card\nKd 1 1 1\nmap_Kd card.png\n")
    v, f, uv = _quad()
    lines = ["mtllib card.mtl", *[f"v {a} {b} {c}" for a, b, c in v], *[f"vt {a} {b}" for a, b in uv],
             "vn 0 0 1", "o card", "usemtl card", *[f"f {a + 1}/{a + 1}/1 {b + 1}/{b + 1}/1 {c + 1}/{c + 1}/1"
                                                     for a, b, c in f]]
    (tmp_path / "card.obj").write_text("\n".join(lines) + "\n")
    frame, cam = _render(tmp_path, "card.obj")
    ref = trimesh.load(tmp_path / "card.obj", process=False, force="mesh")
    ray, tri, bary = _oracle_hits(trimesh.Trimesh(ref.vertices, ref.faces, process=False), cam)
    assert len(ray) > 0.2 * W * H
    st = np.einsum("ij,ijk->ik", bary, ref.visual.uv[ref.faces[tri]])
    texels = srgb_decode(_texel(np.asarray(Image.open(tmp_path / "card.png")), st)[:, :3].astype(np.uint8))
    inside = _inside_blocks(st)
    assert inside.mean() > 0.8
    _agree(np.asarray(frame.albedo).reshape(-1, 3)[ray][inside], texels[inside], 0.99)

