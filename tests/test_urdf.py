"""URDF robots: every link's world transform against yourdfpy's forward kinematics, and bad URDFs."""
import math

import numpy as np
import pytest

from hierusd import InputError, build_model, load_urdf, set_pose
from hierusd.cli.main import main
from tests._urdfgen import random_urdf

yourdfpy = pytest.importorskip("yourdfpy")


def _link_prims(stage, links):
    from pxr import Usd

    found = {}
    for prim in Usd.PrimRange.Stage(stage, Usd.TraverseInstanceProxies()):
        if prim.GetName() in links:
            found.setdefault(prim.GetName(), prim)
    return found


def _check_fk(tmp_path, text, links, rng, configs=50, tol=1e-9):
    from pxr import Usd, UsdGeom

    from hierusd.usd.gf import from_gf

    path = tmp_path / "robot.urdf"
    path.write_text(text)
    ref = yourdfpy.URDF.load(str(path), build_scene_graph=True, load_meshes=False)
    model = load_urdf(path, on_warning=lambda s: None)
    stage = build_model(model, tmp_path / "robot.usda")
    prims = _link_prims(stage, set(links))
    assert set(prims) == set(links)
    dofs = model.dofs()
    joints = {j.name: j for j in ref.robot.joints}
    for _ in range(configs):
        cfg = []
        pose = {}
        for name in ref.actuated_joint_names:
            j = joints[name]
            if j.type == "continuous":
                q = float(rng.uniform(-2 * math.pi, 2 * math.pi))
            else:
                q = float(rng.uniform(j.limit.lower, j.limit.upper))
            cfg.append(q)
            pose[name] = math.degrees(q) if j.type != "prismatic" else q
        assert set(pose) == {n for n, (_, d) in dofs.items() if d.driven_by is None}
        ref.update_cfg(np.array(cfg))
        set_pose(stage, pose)
        cache = UsdGeom.XformCache(Usd.TimeCode.Default())
        for lk in links:
            want = ref.get_transform(frame_to=lk, frame_from=ref.base_link)
            got = from_gf(cache.GetLocalToWorldTransform(prims[lk]))
            assert np.abs(got - want).max() < tol, (lk, np.abs(got - want).max())


@pytest.mark.parametrize("kind", ["chain", "tree", "axes", "prismatic_mimic", "rpy"])
def test_links_match_yourdfpy(tmp_path, kind):
    rng = np.random.default_rng(abs(hash(kind)) % 2**32)
    opts = {"chain": dict(tree=False), "tree": dict(tree=True), "axes": dict(tree=True, prismatic=False),
            "prismatic_mimic": dict(tree=False, prismatic=True, mimic=True),
            "rpy": dict(tree=False, off_axis=False, mimic=False)}[kind]
    text, links = random_urdf(rng, 17, **opts)
    _check_fk(tmp_path, text, links, rng)


def test_off_axis_joint_is_one_driven_op(tmp_path):
    from pxr import UsdGeom

    text = """<robot name="r"><link name="a"/><link name="b"/>
      <joint name="j" type="revolute"><parent link="a"/><child link="b"/>
        <axis xyz="0 -1 1"/><limit lower="-1.5707963267948966" upper="0.5"/></joint></robot>"""
    (tmp_path / "r.urdf").write_text(text)
    stage = build_model(tmp_path / "r.urdf", tmp_path / "r.usda")
    prim = stage.GetPrimAtPath("/r/a/b")
    order = [str(t) for t in UsdGeom.Xformable(prim).GetXformOpOrderAttr().Get()]
    assert order == ["xformOp:rotateXYZ:axis", "xformOp:rotateY", "!invert!xformOp:rotateXYZ:axis"]
    assert prim.GetAttribute("hierusd:dof:j:op").Get() == "xformOp:rotateY"
    assert prim.GetAttribute("hierusd:dof:j:lower").Get() == pytest.approx(-90.0, abs=1e-12)
    assert prim.GetAttribute("hierusd:dof:j:upper").Get() == pytest.approx(math.degrees(0.5), abs=1e-12)


def test_mimic_is_the_dof_coupling(tmp_path):
    text = """<robot name="r"><link name="a"/><link name="b"/><link name="c"/>
      <joint name="j1" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>
        <limit lower="-1" upper="1"/></joint>
      <joint name="j2" type="revolute"><parent link="b"/><child link="c"/><axis xyz="0 0 1"/>
        <limit lower="-3" upper="3"/><mimic joint="j1" multiplier="-2" offset="0.25"/></joint></robot>"""
    (tmp_path / "r.urdf").write_text(text)
    stage = build_model(tmp_path / "r.urdf", tmp_path / "r.usda")
    prim = stage.GetPrimAtPath("/r/a/b/c")
    assert prim.GetAttribute("hierusd:dof:j2:drivenBy").Get() == "j1"
    assert prim.GetAttribute("hierusd:dof:j2:gain").Get() == -2.0
    assert prim.GetAttribute("hierusd:dof:j2:offset").Get() == pytest.approx(math.degrees(0.25))
    written = set_pose(stage, {"j1": 30.0})
    assert written["j2"] == pytest.approx(-60.0 + math.degrees(0.25))
    assert prim.GetAttribute("xformOp:rotateZ").Get() == pytest.approx(-60.0 + math.degrees(0.25))
    from hierusd import animate

    samples = animate(stage, {"j1": [(0, -10.0), (24, 50.0)]})
    assert samples["j2"] == [(0.0, 20.0 + math.degrees(0.25)), (24.0, -100.0 + math.degrees(0.25))]
    assert prim.GetAttribute("xformOp:rotateZ").Get(12) == pytest.approx(-40.0 + math.degrees(0.25))


def test_collisions_are_guides_and_visuals_are_drawn(tmp_path):
    from pxr import Usd, UsdGeom

    text = """<robot name="r"><link name="a">
      <visual><origin xyz="0 0 1"/><geometry><box size="1 2 3"/></geometry></visual>
      <collision><geometry><cylinder radius="0.5" length="2"/></geometry></collision></link></robot>"""
    (tmp_path / "r.urdf").write_text(text)
    stage = build_model(tmp_path / "r.urdf", tmp_path / "r.usda")
    col = stage.GetPrimAtPath("/r/a/collisions")
    assert UsdGeom.Imageable(col).ComputePurpose() == UsdGeom.Tokens.guide
    cache = UsdGeom.BBoxCache(Usd.TimeCode.Default(), [UsdGeom.Tokens.default_])
    box = cache.ComputeWorldBound(stage.GetPrimAtPath("/r")).ComputeAlignedRange()
    assert np.allclose(box.GetMin(), (-0.5, -1, -0.5)) and np.allclose(box.GetMax(), (0.5, 1, 2.5))


BAD = {
    "unknown parent": ('<robot name="r"><link name="a"/><link name="b"/><joint name="j" type="fixed">'
                       '<parent link="x"/><child link="b"/></joint></robot>',
                       "r.urdf:1: <joint name=\"j\">: parent link 'x' is not a link of the robot (links: a, b)"),
    "two roots": ('<robot name="r"><link name="a"/><link name="b"/></robot>',
                  'r.urdf:1: <robot name="r">: needs exactly one root link (one that is no joint\'s child), '
                  'found 2: a, b'),
    "cycle": ('<robot name="r">\n<link name="a"/>\n<link name="b"/>\n<joint name="j1" type="fixed"><parent link="a"/>'
              '<child link="b"/></joint>\n<joint name="j2" type="fixed"><parent link="b"/><child link="a"/></joint>'
              '</robot>', "r.urdf:5: <joint name=\"j2\">: the joints make a cycle: a -> b -> a"),
    "no child": ('<robot name="r"><link name="a"/><joint name="j" type="fixed"><parent link="a"/></joint></robot>',
                 'r.urdf:1: <joint name="j">: has no <child link="...">'),
    "limits": ('<robot name="r"><link name="a"/><link name="b"/>\n<joint name="j" type="revolute"><parent link="a"/>'
               '<child link="b"/>\n<limit lower="1" upper="-1"/></joint></robot>',
               "r.urdf:3: <limit>: lower limit 1 > upper limit -1 (joint 'j')"),
    "missing mesh": ('<robot name="r"><link name="a"><visual><geometry>\n<mesh filename="meshes/nope.stl"/>'
                     '</geometry></visual></link></robot>', 'r.urdf:2: <mesh filename="meshes/nope.stl">: mesh file '
                     'not found (looked for {tmp}/meshes/nope.stl)'),
    "not xml": ('<robot name="r"><link name="a">', "r.urdf:1: not valid XML: no element found (column 32)"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_urdf_is_one_line_exit_2_nothing_written(tmp_path, case, capsys, monkeypatch):
    text, want = BAD[case]
    monkeypatch.chdir(tmp_path)
    (tmp_path / "r.urdf").write_text(text)
    with pytest.raises(InputError):
        load_urdf("r.urdf")
    code = main(["build", "r.urdf", "-o", "r.usda"])
    err = capsys.readouterr().err
    assert code == 2
    assert err == f"hierusd build: error: {want.format(tmp=tmp_path)}\n"
    assert not (tmp_path / "r.usda").exists() and not list(tmp_path.glob(".r.*"))


def test_unreadable_mesh_names_the_urdf_line(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "junk.stl").write_bytes(b"\x00\x01 not a mesh")
    (tmp_path / "r.urdf").write_text('<robot name="r"><link name="a"><visual><geometry>\n'
                                     '<mesh filename="junk.stl"/></geometry></visual></link></robot>')
    assert main(["build", "r.urdf", "-o", "r.usda"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("hierusd build: error: r.urdf:2: <mesh>: cannot read ")
    assert "junk.stl" in err and err.count("\n") == 1
    assert not (tmp_path / "r.usda").exists()


def test_package_path_resolves_meshes(tmp_path):
    import trimesh

    pkg = tmp_path / "ws" / "my_robot" / "meshes"
    pkg.mkdir(parents=True)
    trimesh.creation.box((1, 1, 1)).export(pkg / "part.stl")
    urdf = tmp_path / "elsewhere" / "r.urdf"
    urdf.parent.mkdir()
    urdf.write_text('<robot name="r"><link name="a"><visual><geometry><mesh filename="package://my_robot/meshes/'
                    'part.stl"/></geometry></visual></link></robot>')
    with pytest.raises(InputError, match="--package-path"):
        load_urdf(urdf)
    model = load_urdf(urdf, package_paths=[tmp_path / "ws"])
    assert main(["build", str(urdf), "-o", str(tmp_path / "r.usda"), "--package-path", str(tmp_path / "ws")]) == 0
    assert model.root.children[0].children[0].geometry.source == str(pkg / "part.stl")


def test_physics_stage_passes_usd_validation_and_has_an_articulation_root(tmp_path):
    from pxr import UsdPhysics

    from hierusd import check_stage

    text, links = random_urdf(np.random.default_rng(11), 8, tree=True)
    (tmp_path / "r.urdf").write_text(text)
    assert main(["build", str(tmp_path / "r.urdf"), "-o", str(tmp_path / "r.usda"), "--physics", "-q"]) == 0
    report = check_stage(tmp_path / "r.usda")
    assert report.ok, report
    from pxr import Usd

    stage = Usd.Stage.Open(str(tmp_path / "r.usda"))
    assert stage.GetDefaultPrim().HasAPI(UsdPhysics.ArticulationRootAPI)
    joints = [p for p in stage.Traverse() if p.IsA(UsdPhysics.Joint)]
    assert len(joints) == sum(1 for j in yourdfpy.URDF.load(str(tmp_path / "r.urdf"), load_meshes=False).robot.joints
                              if j.type != "fixed")


def test_the_sample_robot_matches_yourdfpy(tmp_path):
    import importlib.util
    from pathlib import Path

    spec = importlib.util.spec_from_file_location(
        "build_samples", Path(__file__).resolve().parent.parent / "samples" / "build_samples.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    urdf = mod.write_sample_urdf(tmp_path / "sample_arm")
    links = [lk.name for lk in yourdfpy.URDF.load(str(urdf), load_meshes=False).robot.links]
    _check_fk(tmp_path, urdf.read_text().replace("meshes/", str(tmp_path / "sample_arm" / "meshes") + "/")
              .replace("package://sample_arm/", ""), links, np.random.default_rng(2))


def test_material_texture_on_a_mesh_visual(tmp_path, recwarn):
    from pxr import Usd, UsdGeom, UsdShade

    from PIL import Image

    from hierusd import check_stage

    Image.fromarray(np.full((2, 2, 3), 90, np.uint8)).save(tmp_path / "skin.png")
    (tmp_path / "m.mtl").write_text("newmtl own\nKd 0.1 0.9 0.1\n")
    (tmp_path / "plate.obj").write_text("mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nvt 0 0\nvt 1 0\nvt 1 1\n"
                                        "usemtl own\nf 1/1 2/2 3/3\n")
    (tmp_path / "r.urdf").write_text(
        '<robot name="r"><material name="skin"><color rgba="1 0.5 0.5 1"/><texture filename="skin.png"/></material>'
        '<link name="a"><visual><geometry><mesh filename="plate.obj"/></geometry><material name="skin"/></visual>'
        '<visual><geometry><box size="1 1 1"/></geometry><material name="skin"/></visual></link></robot>')
    stage = build_model(load_urdf(tmp_path / "r.urdf"), tmp_path / "out" / "r.usda")
    assert any("a material <texture> on a box visual is not drawn" in str(w.message) for w in recwarn)
    (mesh,) = [p for p in Usd.PrimRange.Stage(stage) if p.IsA(UsdGeom.Mesh)]
    mat, rel = UsdShade.MaterialBindingAPI(mesh).ComputeBoundMaterial()
    assert mat.GetPath() == "/r/a/visual/Geom/Looks/skin_texture"  # over the OBJ's own "own" material
    surf = mat.ComputeSurfaceSource()[0]
    (src,), _ = surf.GetInput("diffuseColor").GetConnectedSources()
    tex = UsdShade.Shader(src.source.GetPrim())
    assert np.allclose(tex.GetInput("scale").Get(), (1.0, 0.5, 0.5, 1.0))
    text = (tmp_path / "out" / "r.usda").read_text()
    assert "@../skin.png@" in text and str(tmp_path) not in text
    assert check_stage(tmp_path / "out" / "r.usda").ok
    (tmp_path / "bad.urdf").write_text('<robot name="r"><link name="a"><visual><geometry><box size="1 1 1"/>'
                                       '</geometry><material name="m">\n<texture filename="nope.png"/></material>'
                                       '</visual></link></robot>')
    with pytest.raises(InputError, match=r"bad.urdf:2: <texture>: texture file not found \(looked for "):
        load_urdf(tmp_path / "bad.urdf")
