"""
A textured sample for the README: a UV test card on a box and a ball, a tiled floor, a gold
GeomSubset face, a distant light and a dome. The card is drawn here (no image ships with the
samples): `write_textured_sample(folder)` writes ``card.png`` and ``textured.usda`` into `folder`.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np


def card_image(size: int = 256) -> np.ndarray:
    """A UV test card: 8 x 8 cells, hue across s, brightness up t, and a white corner mark at st (0, 0)."""
    yy, xx = np.mgrid[0:size, 0:size]
    s = (xx + 0.5) / size
    t = 1.0 - (yy + 0.5) / size  # row 0 is the top of the file, t = 1
    cell = ((np.floor(s * 8) + np.floor(t * 8)) % 2)[..., None]
    hue = s[..., None] * 6.0
    rgb = np.clip(np.abs(((hue + np.array([0.0, 4.0, 2.0])) % 6.0) - 3.0) - 1.0, 0.0, 1.0)
    rgb = rgb * (0.35 + 0.55 * t[..., None]) * (0.75 + 0.25 * cell)
    mark = ((s < 0.22) & (t < 0.06)) | ((s < 0.06) & (t < 0.22))  # an L at the bottom-left
    rgb[mark] = 1.0
    return np.clip(np.round(rgb * 255), 0, 255).astype(np.uint8)


def _box(half: float):
    """Points, face counts, indices and face-varying st of a box, one whole card per face."""
    pts, idx, st = [], [], []
    faces = [((0, 0, 1), (1, 0, 0), (0, 1, 0)), ((0, 0, -1), (-1, 0, 0), (0, 1, 0)),
             ((1, 0, 0), (0, 0, -1), (0, 1, 0)), ((-1, 0, 0), (0, 0, 1), (0, 1, 0)),
             ((0, 1, 0), (1, 0, 0), (0, 0, -1)), ((0, -1, 0), (1, 0, 0), (0, 0, 1))]
    for n, u, v in faces:
        n, u, v = (np.array(x, float) for x in (n, u, v))
        for du, dv, uv in ((-1, -1, (0, 0)), (1, -1, (1, 0)), (1, 1, (1, 1)), (-1, 1, (0, 1))):
            idx.append(len(pts))
            pts.append(half * (n + du * u + dv * v))
            st.append(uv)
    return pts, [4] * 6, idx, st


def _ball(radius: float, seg: int = 48, rings: int = 24):
    pts, st, idx, counts = [], [], [], []
    for j in range(rings + 1):
        phi = math.pi * j / rings
        for i in range(seg + 1):
            th = 2 * math.pi * i / seg
            pts.append((radius * math.sin(phi) * math.sin(th), radius * math.cos(phi), radius * math.sin(phi) *
                        math.cos(th)))
            st.append((i / seg, 1 - j / rings))
    for j in range(rings):
        for i in range(seg):
            a = j * (seg + 1) + i
            idx += [a, a + seg + 1, a + seg + 2, a + 1]
            counts.append(4)
    return pts, counts, idx, st


def write_textured_sample(folder) -> Path:
    """Write ``card.png`` and ``textured.usda`` into `folder`; returns the stage's path."""
    from PIL import Image
    from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux, UsdShade

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    Image.fromarray(card_image()).save(folder / "card.png")
    stage = Usd.Stage.CreateNew(str(folder / "textured.usda"))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    world = UsdGeom.Xform.Define(stage, "/World")
    stage.SetDefaultPrim(world.GetPrim())

    def material(name, tiles=1.0, **consts):
        mat = UsdShade.Material.Define(stage, f"/World/Looks/{name}")
        ps = UsdShade.Shader.Define(stage, f"/World/Looks/{name}/Surface")
        ps.CreateIdAttr("UsdPreviewSurface")
        for k, v in consts.items():
            ps.CreateInput(k, Sdf.ValueTypeNames.Color3f if isinstance(v, tuple) else Sdf.ValueTypeNames.Float).Set(v)
        if "diffuseColor" not in consts:
            rd = UsdShade.Shader.Define(stage, f"/World/Looks/{name}/St")
            rd.CreateIdAttr("UsdPrimvarReader_float2")
            rd.CreateInput("varname", Sdf.ValueTypeNames.String).Set("st")
            src = rd
            if tiles != 1.0:
                t2 = UsdShade.Shader.Define(stage, f"/World/Looks/{name}/Tile")
                t2.CreateIdAttr("UsdTransform2d")
                t2.CreateInput("in", Sdf.ValueTypeNames.Float2).ConnectToSource(rd.ConnectableAPI(), "result")
                t2.CreateInput("scale", Sdf.ValueTypeNames.Float2).Set((tiles, tiles))
                src = t2
            tex = UsdShade.Shader.Define(stage, f"/World/Looks/{name}/Card")
            tex.CreateIdAttr("UsdUVTexture")
            tex.CreateInput("file", Sdf.ValueTypeNames.Asset).Set("./card.png")
            tex.CreateInput("wrapS", Sdf.ValueTypeNames.Token).Set("repeat")
            tex.CreateInput("wrapT", Sdf.ValueTypeNames.Token).Set("repeat")
            tex.CreateInput("st", Sdf.ValueTypeNames.Float2).ConnectToSource(src.ConnectableAPI(), "result")
            ps.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).ConnectToSource(tex.ConnectableAPI(), "rgb")
        mat.CreateSurfaceOutput().ConnectToSource(ps.ConnectableAPI(), "surface")
        return mat

    card = material("Card", roughness=0.45)
    floor_mat = material("Floor", tiles=6.0, roughness=0.8)
    gold = material("Gold", diffuseColor=(1.0, 0.78, 0.34), metallic=1.0, roughness=0.3)

    def mesh(path, geo, xlate, mat):
        pts, counts, idx, st = geo
        m = UsdGeom.Mesh.Define(stage, path)
        m.CreatePointsAttr([Gf.Vec3f(*p) for p in pts])
        m.CreateFaceVertexCountsAttr(counts)
        m.CreateFaceVertexIndicesAttr(idx)
        interp = UsdGeom.Tokens.faceVarying if len(st) == len(idx) and len(st) != len(pts) else UsdGeom.Tokens.vertex
        UsdGeom.PrimvarsAPI(m).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, interp).Set(st)
        m.AddTranslateOp().Set(Gf.Vec3d(*xlate))
        UsdShade.MaterialBindingAPI.Apply(m.GetPrim()).Bind(mat)
        return m

    box_pts, box_counts, box_idx, box_st = _box(0.7)
    box = mesh("/World/Box", (box_pts, box_counts, list(range(24)), box_st), (-0.9, 0.7, 0.0), card)
    box.CreateSubdivisionSchemeAttr("none")
    sub = UsdShade.MaterialBindingAPI(box.GetPrim()).CreateMaterialBindSubset("top", [4])
    UsdShade.MaterialBindingAPI.Apply(sub.GetPrim()).Bind(gold)
    mesh("/World/Ball", _ball(0.7), (0.9, 0.7, 0.3), card)
    fl = mesh("/World/Floor", ([(-3, 0, -3), (3, 0, -3), (3, 0, 3), (-3, 0, 3)], [4], [0, 3, 2, 1],
                               [(0, 0), (0, 1), (1, 1), (1, 0)]), (0, 0, 0), floor_mat)
    fl.CreateSubdivisionSchemeAttr("none")
    sun = UsdLux.DistantLight.Define(stage, "/World/Sun")
    sun.CreateIntensityAttr(2.6)
    sun.CreateNormalizeAttr(True)
    sun.AddRotateXYZOp().Set(Gf.Vec3f(-50.0, 35.0, 0.0))
    sky = UsdLux.DomeLight.Define(stage, "/World/Sky")
    sky.CreateColorAttr(Gf.Vec3f(0.55, 0.65, 0.8))
    sky.CreateIntensityAttr(0.5)
    stage.Save()
    return folder / "textured.usda"
