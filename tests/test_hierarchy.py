"""Building hierarchical models: xformOps are the notes' incremental matrices; oracles are numpy and XformCache."""
import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hierusd.geometry import xforms
from hierusd.errors import InputError
from hierusd.authoring.hierarchy import build_model, load_model
from hierusd.inputs.model import DOF, Geometry, Model, Node, Op

MODELS = pytest.importorskip("pathlib").Path(__file__).resolve().parent.parent / "samples" / "models"


def world(stage, path, time=None):
    from pxr import Usd, UsdGeom

    t = Usd.TimeCode.Default() if time is None else Usd.TimeCode(time)
    return np.array(UsdGeom.XformCache(t).GetLocalToWorldTransform(stage.GetPrimAtPath(path))).T


def op_order(stage, path):
    return [str(t) for t in stage.GetPrimAtPath(path).GetAttribute("xformOpOrder").Get()]


@pytest.fixture(scope="module")
def arm():
    return build_model(MODELS / "robot_arm.json")


@pytest.fixture(scope="module")
def humanoid():
    return build_model(MODELS / "humanoid.json")


def test_arm_ops_are_the_notes_matrices(arm):
    # FACTS 4.2: /Arm [rotateY]; /Arm/Lower [translate(0,2,0), rotateZ]; /Arm/Lower/Upper [translate(0,5,0), rotateZ]
    assert op_order(arm, "/Arm") == ["xformOp:rotateY"]
    assert op_order(arm, "/Arm/Lower") == ["xformOp:translate", "xformOp:rotateZ"]
    assert op_order(arm, "/Arm/Lower/Upper") == ["xformOp:translate", "xformOp:rotateZ"]
    assert tuple(arm.GetPrimAtPath("/Arm/Lower").GetAttribute("xformOp:translate").Get()) == (0, 2, 0)
    assert tuple(arm.GetPrimAtPath("/Arm/Lower/Upper").GetAttribute("xformOp:translate").Get()) == (0, 5, 0)
    assert arm.GetDefaultPrim().GetPath().pathString == "/Arm"
    # geometry: unit cube (size 1) with [translate(0, h/2, 0), scale(w, h, w)]
    for path, (w, h) in {"/Arm/Geom": (5, 2), "/Arm/Lower/Geom": (0.5, 5), "/Arm/Lower/Upper/Geom": (0.5, 5)}.items():
        cube = arm.GetPrimAtPath(path)
        assert cube.GetTypeName() == "Cube" and cube.GetAttribute("size").Get() == 1
        assert op_order(arm, path) == ["xformOp:translate", "xformOp:scale"]
        assert tuple(cube.GetAttribute("xformOp:translate").Get()) == (0, h / 2, 0)
        assert tuple(cube.GetAttribute("xformOp:scale").Get()) == (w, h, w)
        # the cube's local matrix is T(0, h/2, 0) S(w, h, w): a unit cube from y=0 to y=h
        np.testing.assert_allclose(np.linalg.inv(world(arm, path.rsplit("/", 1)[0])) @ world(arm, path),
                                   xforms.translate((0, h / 2, 0)) @ xforms.scale((w, h, w)), atol=1e-12)


def _set(stage, **values):
    from hierusd.authoring.articulation import set_pose

    set_pose(stage, values)


@settings(max_examples=40, deadline=None)
@given(st.floats(-180, 180), st.floats(-180, 180), st.floats(-180, 180))
def test_arm_fk_random_poses(arm, theta, phi, psi):
    _set(arm, theta=theta, phi=phi, psi=psi)
    h1, h2 = 2.0, 5.0
    expect = (xforms.rotate_y(theta) @ xforms.translate((0, h1, 0)) @ xforms.rotate_z(phi)
              @ xforms.translate((0, h2, 0)) @ xforms.rotate_z(psi))
    # independent numpy: explicit cos/sin matrices
    c, s = math.cos, math.sin
    t, p, q = map(math.radians, (theta, phi, psi))
    Ry = np.array([[c(t), 0, s(t), 0], [0, 1, 0, 0], [-s(t), 0, c(t), 0], [0, 0, 0, 1]])

    def Rz(a):
        return np.array([[c(a), -s(a), 0, 0], [s(a), c(a), 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])

    def Ty(h):
        m = np.eye(4)
        m[1, 3] = h
        return m

    by_hand = Ry @ Ty(h1) @ Rz(p) @ Ty(h2) @ Rz(q)
    got = world(arm, "/Arm/Lower/Upper")
    np.testing.assert_allclose(expect, by_hand, atol=1e-12)
    np.testing.assert_allclose(got, expect, atol=1e-9, rtol=0)
    # and our own traversal agrees with XformCache
    from hierusd.inspection.traversal import traverse_dfs

    ours = {str(p.GetPath()): m for p, m in traverse_dfs(arm)}
    np.testing.assert_allclose(ours["/Arm/Lower/Upper"], got, atol=1e-9, rtol=0)


def test_arm_fk_golden(arm):
    _set(arm, theta=0, phi=90, psi=0)
    np.testing.assert_allclose(world(arm, "/Arm/Lower/Upper")[:3, 3], (-5, 2, 0), atol=1e-12)
    _set(arm, theta=0, phi=0, psi=0)
    np.testing.assert_allclose(world(arm, "/Arm/Lower/Upper")[:3, 3], (0, 7, 0), atol=1e-12)


def test_humanoid_head_pivot_pattern(humanoid):
    # FACTS 3.3 / 4.1: [translate(0,th), translate:pivot(0,hh/2), rotateX, rotateY, !invert!translate:pivot]
    assert op_order(humanoid, "/torso/head") == [
        "xformOp:translate", "xformOp:translate:pivot", "xformOp:rotateX", "xformOp:rotateY",
        "!invert!xformOp:translate:pivot"]
    prim = humanoid.GetPrimAtPath("/torso/head")
    assert set(prim.GetAppliedSchemas()) >= {"HierusdDofAPI:head1", "HierusdDofAPI:head2"}
    th, hh = 5.0, 1.5
    for h1, h2, torso in [(0, 0, 0), (30, -45, 10), (-170, 120, 90), (90, 90, -33.3)]:
        _set(humanoid, head1=h1, head2=h2, torso=torso)
        # Angel's figure.js: T(0, torsoH + 0.5 headH) Rx(h1) Ry(h2) T(0, -0.5 headH), under the torso's Ry
        angel = (xforms.rotate_y(torso) @ xforms.translate((0, th + 0.5 * hh, 0)) @ xforms.rotate_x(h1)
                 @ xforms.rotate_y(h2) @ xforms.translate((0, -0.5 * hh, 0)))
        np.testing.assert_allclose(world(humanoid, "/torso/head"), angel, atol=1e-9, rtol=0)
        # the same rotation is rotateYXZ(h1, h2, 0) (FACTS 3.2), not rotateXYZ
        np.testing.assert_allclose(xforms.rotate_x(h1) @ xforms.rotate_y(h2),
                                   xforms.rotate_euler("YXZ", (h1, h2, 0)), atol=1e-12)
    _set(humanoid, head1=0, head2=0, torso=0)


def test_humanoid_defaults_and_limbs(humanoid):
    from hierusd.authoring.articulation import read_pose

    pose = read_pose(humanoid)
    assert len(pose) == 11
    assert pose["leftUpperLeg"] == 180 and pose["rightUpperLeg"] == 180
    assert sum(v for k, v in pose.items() if "UpperLeg" not in k) == 0
    # legs hang down: the lower leg's joint is 3 below the hip at (-1.5, 0.3)
    np.testing.assert_allclose(world(humanoid, "/torso/leftUpperLeg/leftLowerLeg")[:3, 3], (-1.5, 0.3 - 3.0, 0),
                               atol=1e-12)
    np.testing.assert_allclose(world(humanoid, "/torso/rightUpperArm/rightLowerArm")[:3, 3], (1.5, 7.5, 0),
                               atol=1e-12)


def test_python_api_matches_json(arm):
    box = lambda w, h: Geometry("box", {"length": w, "width": w, "height": h})  # noqa: E731
    upper = Node("Upper", box(0.5, 5), [Op("translate", (0, 5, 0)), Op("rotateZ")], [DOF("psi", "rotateZ", -180, 180)])
    lower = Node("Lower", box(0.5, 5), [Op("translate", (0, 2, 0)), Op("rotateZ")],
                 [DOF("phi", "rotateZ", -180, 180)], [upper])
    root = Node("Arm", box(5, 2), [Op("rotateY")], [DOF("theta", "rotateY", -180, 180)], [lower])
    stage = build_model(root)
    for path in ("/Arm", "/Arm/Lower", "/Arm/Lower/Upper", "/Arm/Lower/Upper/Geom"):
        assert op_order(stage, path) == op_order(arm, path)
    _set(arm, theta=0, phi=0, psi=0)
    np.testing.assert_allclose(world(stage, "/Arm/Lower/Upper"), world(arm, "/Arm/Lower/Upper"), atol=1e-12)
    np.testing.assert_allclose(lower.local_matrix({"phi": 30}),
                               xforms.translate((0, 2, 0)) @ xforms.rotate_z(30), atol=1e-12)


def test_instances_share_one_prototype_and_edits_propagate():
    from pxr import UsdGeom

    stage = build_model(MODELS / "car.json")
    protos = stage.GetPrototypes()
    assert len(protos) == 1
    wheels = [stage.GetPrimAtPath(f"/Car/Wheel{w}") for w in ("FL", "FR", "RL", "RR")]
    assert all(w.IsInstance() and w.GetPrototype() == protos[0] for w in wheels)
    cyl = [p for p in protos[0].GetChildren()[0].GetChildren() if p.GetTypeName() == "Cylinder"]
    assert cyl, "the wheel's cylinder is in the prototype"
    # edit the one shared source: every wheel changes
    src = stage.GetPrimAtPath("/Symbols/wheel/Geom/Geom")
    src.GetAttribute("radius").Set(0.55)
    for w in wheels:
        proxy = stage.GetPrimAtPath(str(w.GetPath()) + "/Geom/Geom")
        assert proxy.IsInstanceProxy() and proxy.GetAttribute("radius").Get() == 0.55
    # instance roots stay editable: their own ops place each wheel
    assert UsdGeom.Xformable(wheels[0]).GetOrderedXformOps()[0].Get() == (1.3, 0.4, 0.9)


def test_hotel_200_rooms_one_prototype_and_small_file(tmp_path):
    inst = build_model(MODELS / "hotel.json", tmp_path / "hotel.usda")
    copies = build_model(MODELS / "hotel.json", tmp_path / "hotel_copies.usda", instancing=False)
    protos = inst.GetPrototypes()
    assert len(protos) == 1 and len(protos[0].GetInstances()) == 200
    assert copies.GetPrototypes() == []
    rooms = [p for p in inst.Traverse() if p.IsInstance()]
    assert len(rooms) == 200
    # same world placement of every bed either way
    for room in ("Floor_0/Room_0", "Floor_3/Room_7", "Floor_9/Room_19"):
        np.testing.assert_allclose(world(inst, f"/Hotel/{room}/Bed"), world(copies, f"/Hotel/{room}/Bed"), atol=1e-12)
    np.testing.assert_allclose(world(inst, "/Hotel/Floor_3/Room_7/Bed")[:3, 3], (7 * 5 - 1.2, 3 * 3 + 0.1, -1.0),
                               atol=1e-12)
    a, b = (tmp_path / "hotel.usda").stat().st_size, (tmp_path / "hotel_copies.usda").stat().st_size
    assert b / a > 10, (a, b)


def test_physics_joints_optional():
    from pxr import UsdPhysics

    stage = build_model(MODELS / "robot_arm.json", physics=True)
    joints = {p.GetName(): p for p in stage.Traverse() if p.IsA(UsdPhysics.RevoluteJoint)}
    assert sorted(joints) == ["phi", "psi", "theta"]
    j = UsdPhysics.RevoluteJoint(joints["phi"])
    assert j.GetAxisAttr().Get() == "Z"
    assert (j.GetLowerLimitAttr().Get(), j.GetUpperLimitAttr().Get()) == (-180, 180)
    assert j.GetBody0Rel().GetTargets()[0].pathString == "/Arm"
    assert j.GetBody1Rel().GetTargets()[0].pathString == "/Arm/Lower"
    assert tuple(j.GetLocalPos0Attr().Get()) == (0, 2, 0)
    hum = build_model(MODELS / "humanoid.json", physics=True)
    names = {p.GetName() for p in hum.Traverse() if p.IsA(UsdPhysics.RevoluteJoint)}
    assert "head1" not in names and len(names) == 9  # the two-DOF head gets no single-axis joint


# ----------------------------------------------------------------------------- bad models

ARM = json.loads((MODELS / "robot_arm.json").read_text())


def _bad(tmp_path, cli, mutate):
    doc = json.loads(json.dumps(ARM))
    mutate(doc)
    src = tmp_path / "bad.json"
    src.write_text(json.dumps(doc))
    out = tmp_path / "out.usda"
    out.write_text("previous contents")
    code, stdout, err = cli("build", src, "-o", out)
    assert code == 2 and stdout == ""
    assert out.read_text() == "previous contents"
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".out")] == []
    return err.replace(str(src), "bad.json")


def test_bad_unknown_parent(tmp_path, cli):
    err = _bad(tmp_path, cli, lambda d: d["nodes"][2].update(parent="Lowr"))
    assert err == ("hierusd build: error: bad.json:1: #/nodes/2/parent: node 'Upper' has unknown parent 'Lowr' "
                   "(nodes: Arm, Lower, Upper)\n")


def test_bad_cycle(tmp_path, cli):
    def cyc(d):
        d["nodes"][1]["parent"] = "Upper"

    err = _bad(tmp_path, cli, cyc)
    assert err == "hierusd build: error: bad.json:1: #/nodes/1/parent: parent cycle: Lower -> Upper -> Lower\n"


def test_bad_dof_on_missing_op(tmp_path, cli):
    err = _bad(tmp_path, cli, lambda d: d["nodes"][2]["dofs"][0].update(op="rotateX"))
    assert err == ("hierusd build: error: bad.json:1: #/nodes/2/dofs/0: DOF 'psi' drives op 'rotateX', which node "
                   "'Upper' does not have (its ops: translate, rotateZ)\n")


def test_bad_limits(tmp_path, cli):
    err = _bad(tmp_path, cli, lambda d: d["nodes"][1]["dofs"][0].update(lower=90, upper=-90))
    assert err == "hierusd build: error: bad.json:1: #/nodes/1/dofs/0: DOF 'phi': lower limit 90 > upper limit -90\n"


def test_bad_default_outside_limits(tmp_path, cli):
    err = _bad(tmp_path, cli, lambda d: d["nodes"][1]["dofs"][0].update(lower=10, upper=20))
    assert err == ("hierusd build: error: bad.json:1: #/nodes/1/dofs/0: DOF 'phi': default 0 is outside its "
                   "limits [10, 20]\n")


def test_bad_duplicate_dof(tmp_path, cli):
    err = _bad(tmp_path, cli, lambda d: d["nodes"][2]["dofs"][0].update(name="phi"))
    assert err == ("hierusd build: error: bad.json:1: #/nodes/2/dofs/0: DOF name 'phi' is used twice "
                   "(nodes 'Lower', 'Upper')\n")


def test_bad_two_roots(tmp_path, cli):
    err = _bad(tmp_path, cli, lambda d: d["nodes"][2].pop("parent"))
    assert err == ("hierusd build: error: bad.json:1: #/nodes: the model needs exactly one root node (no parent), "
                   "found 2: Arm, Upper\n")


def test_bad_unknown_key_is_a_schema_error(tmp_path, cli):
    err = _bad(tmp_path, cli, lambda d: d["nodes"][0].update(colour=[1, 0, 0]))
    assert err == "hierusd build: error: bad.json:1: #/nodes/0: unknown key(s) ('colour' was unexpected)\n"


def test_bad_unknown_part(tmp_path, cli):
    err = _bad(tmp_path, cli, lambda d: d["nodes"].append({"name": "W", "parent": "Arm", "instance": "wheel"}))
    assert err == "hierusd build: error: bad.json:1: #/nodes/3: node 'W' instances unknown part 'wheel' (parts: none)\n"


def test_bad_symbol_parameter(tmp_path, cli):
    err = _bad(tmp_path, cli, lambda d: d["nodes"][1]["geometry"]["params"].update(radius=2))
    assert err.startswith("hierusd build: error: bad.json:1: #/nodes/1/geometry: ")
    assert "radius" in err


def test_bad_json_syntax(tmp_path, cli):
    src = tmp_path / "bad.json"
    src.write_text('{"nodes": [\n  {"name": "a",}\n]}')
    code, _, err = cli("build", src, "-o", tmp_path / "o.usda")
    assert code == 2 and err.startswith(f"hierusd build: error: {src}:2: not valid JSON")
    assert not (tmp_path / "o.usda").exists()


def test_api_errors_without_a_file():
    with pytest.raises(InputError, match=r"DOF 'x': lower limit 5 > upper limit 1"):
        DOF("x", "rotateX", 5, 1)
    with pytest.raises(InputError, match=r"DOF 'x' drives op 'rotateZ', which node 'n' does not have"):
        Node("n", ops=[Op("rotateX")], dofs=[DOF("x", "rotateZ")])
    with pytest.raises(InputError, match=r"'!invert!translate:pivot' has no earlier op 'translate:pivot'"):
        Node("n", ops=[Op("!invert!translate:pivot")])
    with pytest.raises(InputError, match=r"prismatic DOF 'd' needs an axis"):
        DOF("d", "translate")
    with pytest.raises(InputError, match=r"DOF 'd' drives op 'scale'"):
        DOF("d", "scale")
    with pytest.raises(InputError, match=r"has two children named 'a'"):
        Node("n", children=[Node("a"), Node("a")])
    with pytest.raises(InputError, match=r"parts instance each other in a cycle: a -> b -> a"):
        Model(root=Node("r", instance="a"), parts={"a": Node("a", children=[Node("x", instance="b")]),
                                                   "b": Node("b", children=[Node("y", instance="a")])})
    with pytest.raises(InputError, match=r"instances part 'a', so it can have neither geometry nor children"):
        Node("n", instance="a", children=[Node("c")])
    with pytest.raises(InputError, match=r"a shared part is the same in every instance"):
        Model(root=Node("r", instance="a"), parts={"a": Node("a", children=[
            Node("x", ops=[Op("rotateX")], dofs=[DOF("x", "rotateX")])])})
    with pytest.raises(InputError, match=r"arrayed node 'a' contains DOFs"):
        Model(root=Node("r", children=[Node("a", ops=[Op("rotateX")], dofs=[DOF("x", "rotateX")],
                                            array=(3, (1, 0, 0)))]))
    with pytest.raises(InputError, match=r"is driven by unknown DOF 'nope'"):
        Model(root=Node("n", ops=[Op("rotateX")], dofs=[DOF("x", "rotateX", driven_by="nope")]))


def test_load_model_returns_values():
    m = load_model(MODELS / "humanoid.json")
    assert [n.name for n, _ in m.root.walk()] == [
        "torso", "head", "leftUpperArm", "leftLowerArm", "rightUpperArm", "rightLowerArm",
        "leftUpperLeg", "leftLowerLeg", "rightUpperLeg", "rightLowerLeg"]
    assert len(m.dofs()) == 11


def test_z_up_boxes_stand_on_z():
    from pxr import UsdGeom

    stage = build_model(MODELS / "robot_arm.json", up_axis="Z")
    assert UsdGeom.GetStageUpAxis(stage) == "Z"
    cube = stage.GetPrimAtPath("/Arm/Lower/Geom")
    assert tuple(cube.GetAttribute("xformOp:translate").Get()) == (0, 0, 2.5)
    assert tuple(cube.GetAttribute("xformOp:scale").Get()) == (0.5, 0.5, 5)
