"""World transforms, explain, PointInstancer instances and flatten, held against USD's own numbers."""
from __future__ import annotations

import math
import tracemalloc
import types

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import hierusd
from hierusd.geometry import xforms
from hierusd.inspection import xformops
from hierusd.inspection._common import usd_number
from hierusd.errors import InputError

from _stages import robot_arm, usd_worlds
from _xfstages import TIMES, build_big, write_features

pxr = pytest.importorskip("pxr")
from pxr import Gf, Sdf, Usd, UsdGeom, Vt  # noqa: E402

TOL = 1e-9


def close(a, b):
    return np.abs(np.asarray(a) - np.asarray(b)).max() <= TOL * max(1.0, np.abs(b).max())


@pytest.fixture(scope="module")
def features(tmp_path_factory):
    return write_features(tmp_path_factory.mktemp("features"))


@pytest.mark.parametrize("held", [False, True], ids=["linear", "held"])
@pytest.mark.parametrize("method", ["cache", "ops"])
def test_every_op_type_matches_xformcache(features, method, held):
    stage = Usd.Stage.Open(str(features))
    if held:
        stage.SetInterpolationType(Usd.InterpolationTypeHeld)
    assert len(stage.GetPrototypes()) == 2  # Room and the nested Chair
    for t in TIMES:
        ref = usd_worlds(stage, t)
        got = list(hierusd.world_transforms(stage, time=t, method=method))
        assert [p for p, _ in got] == list(ref), "same prims, same PrimRange order"
        for path, m in got:
            assert m.shape == (4, 4) and not m.flags.writeable
            assert close(m, ref[path]), (t, path, m, ref[path])


def test_proxies_and_reset_inside_prototype(features):
    worlds = dict(hierusd.world_transforms(features))
    # the Lamp resets the xform stack inside the prototype: it ignores the instance
    lamp = worlds["/World/Hotel/Room_2/Bed/Lamp"]
    assert np.allclose(lamp[:3, 3], (7, 8, 9)) and np.allclose(lamp[:3, :3], np.eye(3))
    # nested instance inside the prototype: Room_1 at (10,0,-3), Seat at (-1,0,0.5), Leg at (0.25,-0.5,0.25)
    assert np.allclose(worlds["/World/Hotel/Room_1/Seat/Leg"][:3, 3], (9.25, -0.5, -2.25))
    # without proxies, the walk stops at the instances
    no_proxy = [p for p, _ in hierusd.world_transforms(features, instance_proxies=False)]
    assert "/World/Hotel/Room_1" in no_proxy and "/World/Hotel/Room_1/Bed" not in no_proxy


def test_subtrees_and_proxy_roots(features):
    ref = usd_worlds(Usd.Stage.Open(str(features)))
    for method in ("cache", "ops"):
        got = list(hierusd.world_transforms(features, ["/World/Hotel/Room_2/Bed", "/World/Ops/Reset"], method=method))
        assert [p for p, _ in got] == ["/World/Hotel/Room_2/Bed", "/World/Hotel/Room_2/Bed/Pillow",
                                       "/World/Hotel/Room_2/Bed/Lamp", "/World/Ops/Reset", "/World/Ops/Reset/Child"]
        for p, m in got:
            assert close(m, ref[p])


def test_time_samples_linear_and_held(features):
    stage = Usd.Stage.Open(str(features))
    ops = {op.name: op.value for op in hierusd.explain_transform(stage, "/World/Ops/Anim", time=13).chain[-1].local.ops}
    assert ops["xformOp:rotateY"] == pytest.approx(180.0)  # 0 -> 360 over 1..25, linear
    assert ops["xformOp:translate"] == pytest.approx((6, 0, 0))
    ops = {op.name: op.value for op in hierusd.explain_transform(stage, "/World/Ops/Anim").chain[-1].local.ops}
    assert ops["xformOp:translate"] == (100, 100, 100)  # the default, not a sample
    stage.SetInterpolationType(Usd.InterpolationTypeHeld)
    ops = {op.name: op.value for op in hierusd.explain_transform(stage, "/World/Ops/Anim", time=19.5).chain[-1].local.ops}
    assert ops["xformOp:rotateY"] == 0.0 and ops["xformOp:translate"] == (6, 0, 0)


# ----------------------------------------------------------------------------- random op stacks
_VEC_TYPES = ("translate", "scale", "rotateXYZ", "rotateXZY", "rotateYXZ", "rotateYZX", "rotateZXY", "rotateZYX")
_SCALAR_TYPES = ("rotateX", "rotateY", "rotateZ", "translateX", "translateY", "translateZ",
                 "scaleX", "scaleY", "scaleZ")

finite = st.floats(-50, 50, allow_nan=False)
angle = st.floats(-720, 720, allow_nan=False)
factor = st.floats(0.1, 5).flatmap(lambda v: st.sampled_from([v, -v]))


@st.composite
def op_spec(draw):
    kind = draw(st.sampled_from(_VEC_TYPES + _SCALAR_TYPES + ("orient", "orient_raw", "transform", "pivot")))
    prec = draw(st.sampled_from(["float", "double", "half"]))
    inverse = draw(st.booleans())
    if kind in ("translate", "pivot"):
        value = tuple(draw(finite) for _ in range(3))
    elif kind == "scale":
        value = tuple(draw(factor) for _ in range(3))
    elif kind.startswith("rotate") and len(kind) == 9:
        value = tuple(draw(angle) for _ in range(3))
    elif kind.startswith("rotate"):
        value = draw(angle)
    elif kind.startswith("translate"):
        value = draw(finite)
    elif kind.startswith("scale"):
        value = draw(factor)
    elif kind == "orient":
        q = np.array([draw(st.floats(-1, 1)) for _ in range(4)])
        if np.linalg.norm(q) < 1e-3:
            q = np.array([1.0, 0, 0, 0])
        value = tuple(q / np.linalg.norm(q))
    elif kind == "orient_raw":  # not normalised: USD's GfRotation semantics
        value = tuple(draw(st.floats(-2, 2)) for _ in range(4))
    else:  # transform: any affine with a well-conditioned linear part
        a = np.array([[draw(st.floats(-2, 2)) for _ in range(3)] for _ in range(3)]) + 3 * np.eye(3)
        value = (a, tuple(draw(finite) for _ in range(3)))
    return kind, prec, inverse, value


def author_ops(prim, specs):
    order = []
    for i, (kind, prec, inverse, value) in enumerate(specs):
        if kind == "pivot":
            name = f"xformOp:translate:pivot{i}"
            prim.CreateAttribute(name, Sdf.ValueTypeNames.Float3).Set(Gf.Vec3f(*value))
            order += [name, f"!invert!{name}"] if not inverse else [f"!invert!{name}", name]
            continue
        op_type = "orient" if kind == "orient_raw" else kind
        name = f"xformOp:{op_type}:op{i}"
        if op_type == "transform":
            a, d = value
            m = np.eye(4)
            m[:3, :3] = a
            m[:3, 3] = d
            attr = prim.CreateAttribute(name, Sdf.ValueTypeNames.Matrix4d)
            attr.Set(Gf.Matrix4d(m.T.tolist()))
        elif op_type == "orient":
            tn, q = {"float": (Sdf.ValueTypeNames.Quatf, Gf.Quatf), "double": (Sdf.ValueTypeNames.Quatd, Gf.Quatd),
                     "half": (Sdf.ValueTypeNames.Quath, Gf.Quath)}[prec]
            prim.CreateAttribute(name, tn).Set(q(value[0], Gf.Vec3d(*value[1:]) if q is Gf.Quatd
                                                 else (Gf.Vec3f(*value[1:]) if q is Gf.Quatf else Gf.Vec3h(*value[1:]))))
        elif isinstance(value, tuple):
            tn, v = {"float": (Sdf.ValueTypeNames.Float3, Gf.Vec3f), "double": (Sdf.ValueTypeNames.Double3, Gf.Vec3d),
                     "half": (Sdf.ValueTypeNames.Half3, Gf.Vec3h)}[prec]
            prim.CreateAttribute(name, tn).Set(v(*value))
        else:
            tn = {"float": Sdf.ValueTypeNames.Float, "double": Sdf.ValueTypeNames.Double,
                  "half": Sdf.ValueTypeNames.Half}[prec]
            prim.CreateAttribute(name, tn).Set(value)
        order.append(("!invert!" if inverse else "") + name)
    return order


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(parent=st.lists(op_spec(), max_size=4), child=st.lists(op_spec(), min_size=1, max_size=5),
       reset=st.booleans())
def test_random_op_stacks_match_xformcache(parent, child, reset):
    stage = Usd.Stage.CreateInMemory()
    a = UsdGeom.Xform.Define(stage, "/A").GetPrim()
    b = UsdGeom.Xform.Define(stage, "/A/B").GetPrim()
    UsdGeom.Xformable(a).GetXformOpOrderAttr().Set(Vt.TokenArray(author_ops(a, parent)))
    order = author_ops(b, child)
    UsdGeom.Xformable(b).GetXformOpOrderAttr().Set(Vt.TokenArray((["!resetXformStack!"] if reset else []) + order))
    ref = usd_worlds(stage)
    for method in ("ops", "cache"):
        got = dict(hierusd.world_transforms(stage, method=method))
        for p in ("/A", "/A/B"):
            assert close(got[p], ref[p]), (method, p, got[p], ref[p])
    exp = hierusd.explain_transform(stage, "/A/B")  # asserts itself against XformCache under STRICT
    assert close(exp.world, ref["/A/B"])
    assert exp.chain[-1].local.resets == reset


def test_usd_quat_semantics_for_non_unit_quaternions():
    # GfRotation(quat): angle 2*acos(w) about the normalised imaginary part
    m = xformops.usd_quat_matrix(0.5, 1, 0, 0)
    assert np.allclose(m, xforms.rotate_x(120))
    assert np.allclose(xformops.usd_quat_matrix(1, 1, 0, 0), np.eye(4))  # acos(1) = 0
    assert np.allclose(xformops.usd_quat_matrix(2, 0, 0, 0), np.eye(4))


# ----------------------------------------------------------------------------- explain
def test_explain_robot_arm_chain():
    exp = hierusd.explain_transform(robot_arm(), "/Arm/Lower/Upper")
    assert [s.path for s in exp.chain] == ["/Arm", "/Arm/Lower", "/Arm/Lower/Upper"]
    assert [op.name for op in exp.chain[1].local.ops] == ["xformOp:translate", "xformOp:rotateZ"]
    assert np.allclose(exp.world[:3, 3], (-5, 2, 0))  # the FK golden of the notes
    # the running product is the notes' R_b . T_la . R_la . T_ua . R_ua, in column form
    X = xforms
    expected = X.rotate_y(0) @ X.translate((0, 2, 0)) @ X.rotate_z(90) @ X.translate((0, 5, 0)) @ X.rotate_z(0)
    assert np.allclose(exp.world, expected)
    for step in exp.chain:
        prod = np.eye(4)
        for op in step.local.ops:
            prod = prod @ op.matrix
        assert np.allclose(prod, step.local.matrix)
    d, u, s = exp.trs
    assert np.allclose(d, (-5, 2, 0)) and np.allclose(u, (0, 0, 90)) and np.allclose(s, 1)
    text = exp.to_text()
    assert "xformOp:rotateZ = 90" in text and "T·R·S of the world matrix: translate (-5, 2, 0)" in text
    d = exp.to_dict()
    assert d["layout"] == "usd" and d["world"][3][:3] == pytest.approx([-5, 2, 0])


def test_explain_pivot_reset_and_shear(features):
    exp = hierusd.explain_transform(features, "/World/Ops/Pivot")
    ops = exp.chain[-1].local.ops
    assert ops[-1].name == "!invert!xformOp:translate:pivot" and ops[-1].inverse
    assert np.allclose(ops[-1].matrix[:3, 3], (0, -0.75, 0))
    exp = hierusd.explain_transform(features, "/World/Ops/Reset/Child")
    assert exp.chain[-2].local.resets and np.allclose(exp.world[:3, 3], (1, 4, 3))
    exp = hierusd.explain_transform(features, "/World/Ops/Sheared")
    assert exp.trs is None and "shear" in exp.trs_note
    assert "no T·R·S decomposition: " in exp.to_text()
    exp = hierusd.explain_transform(features, "/World/Ops/Scoped/Box")
    ops_world = exp.chain[1].world  # /World/Ops; the Scope's own xformOps are ignored
    assert not exp.chain[-2].local.xformable
    assert np.allclose(exp.world, ops_world @ xforms.translate((0, 0, 1)))
    exp = hierusd.explain_transform(features, "/World/Ops/Gaps")
    assert [op.value for op in exp.chain[-1].local.ops] == [(1.0, 1.0, 1.0), None, None]
    exp = hierusd.explain_transform(features, "/World/Hotel/Room_2/Seat/Leg")  # an instance proxy
    assert [s.path for s in exp.chain][-2:] == ["/World/Hotel/Room_2/Seat", "/World/Hotel/Room_2/Seat/Leg"]


def test_bad_inputs_raise_input_error(features, tmp_path):
    with pytest.raises(InputError, match="no such prim"):
        list(hierusd.world_transforms(features, ["/World/Nope"]))
    with pytest.raises(InputError, match="not an absolute prim path"):
        list(hierusd.world_transforms(features, ["World"]))
    with pytest.raises(InputError, match="no such prim"):
        hierusd.explain_transform(features, "/Nope")
    with pytest.raises(InputError, match="time must be finite"):
        list(hierusd.world_transforms(features, time=math.inf))
    with pytest.raises(InputError, match="no such file"):
        list(hierusd.world_transforms(tmp_path / "missing.usda"))
    bad = tmp_path / "bad.usda"
    bad.write_text("#usda 1.0\ndef Xform \"A\" {\n double3 xformOp:rotateX = (1, 2, 3)\n"
                   " uniform token[] xformOpOrder = [\"xformOp:rotateX\"]\n}\n")
    with pytest.raises(InputError, match=r"</A>: .*rotateX"):
        list(hierusd.world_transforms(bad, method="ops"))
    with pytest.raises(InputError, match=r"</A>: Invalid combination of opType \(TypeRotateX\) and opVal \(\(1, 2, 3\)\)\.$"):
        list(hierusd.world_transforms(bad))
    bad.write_text("#usda 1.0\ndef Xform \"A\" {\n uniform token[] xformOpOrder = [\"xformOp:wobble\"]\n}\n")
    with pytest.raises(InputError, match="not a known xformOp type"):
        hierusd.explain_transform(bad, "/A")


# ----------------------------------------------------------------------------- streaming
def test_world_transforms_streams(tmp_path):
    path = tmp_path / "big.usdc"
    build_big(path, 3000)
    gen = hierusd.world_transforms(path)
    assert isinstance(gen, types.GeneratorType)
    first = next(gen)
    assert first[0] == "/World"
    gen.close()


def _python_peak(path) -> int:
    import io

    class Sink(io.TextIOBase):
        def write(self, s):
            return len(s)

    stage = Usd.Stage.Open(str(path))
    tracemalloc.start()
    hierusd.write_xforms(stage, Sink(), as_json=True)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return peak


def test_json_writer_memory_is_flat_in_prim_count(tmp_path):
    small, big = tmp_path / "small.usdc", tmp_path / "big.usdc"
    build_big(small, 5000)
    build_big(big, 20000)
    p_small, p_big = _python_peak(small), _python_peak(big)
    assert p_big < 1.5 * p_small + 200_000, (p_small, p_big)


def test_big_stage_json_matches_xformcache(tmp_path):
    import io
    import json

    path = tmp_path / "big.usdc"
    n = build_big(path, 6000)
    buf = io.StringIO()
    assert hierusd.write_xforms(path, buf, as_json=True) == n
    doc = json.loads(buf.getvalue())
    ref = usd_worlds(Usd.Stage.Open(str(path)))
    assert doc["layout"] == "usd" and doc["count"] == n == len(ref)
    assert [e["path"] for e in doc["prims"]] == list(ref)
    for e in doc["prims"]:
        assert close(np.array(e["matrix"]).T, ref[e["path"]])


@given(st.floats(allow_nan=True, allow_infinity=True))
def test_usd_number_prints_like_gf(x):
    expected = str(Gf.Vec2d(x, 0))[1:].split(",")[0]
    assert usd_number(x) == expected


# ----------------------------------------------------------------------------- PointInstancer
def quat_rows_unnormalised(q):
    """The textbook quaternion matrix (column form) without normalising: what a half-precision quath gives."""
    w, (x, y, z) = float(q.GetReal()), map(float, q.GetImaginary())
    m = np.eye(4)
    m[:3, :3] = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                 [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                 [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]
    return m


def test_instance_transforms_match_their_definition(features):
    stage = Usd.Stage.Open(str(features))
    (it,) = list(hierusd.instance_transforms(stage))
    assert it.path == "/World/Crowd" and it.prototypes == ("/World/Crowd/Protos/Ball", "/World/Crowd/Protos/Block")
    assert it.ids.tolist() == [10, 11, 12, 13] and it.proto_indices.tolist() == [0, 1, 0, 1]
    pi = UsdGeom.PointInstancer(stage.GetPrimAtPath("/World/Crowd"))
    cache = UsdGeom.XformCache()
    W = np.array(cache.GetLocalToWorldTransform(pi.GetPrim())).T
    X = xforms
    pos, ori, sc = pi.GetPositionsAttr().Get(), pi.GetOrientationsAttr().Get(), pi.GetScalesAttr().Get()
    for k in range(4):
        proto = stage.GetPrimAtPath(it.prototypes[it.proto_indices[k]])
        P = np.array(cache.GetLocalTransformation(proto)[0]).T
        R = quat_rows_unnormalised(ori[k])
        expected = W @ X.translate(tuple(pos[k])) @ R @ X.scale(tuple(sc[k])) @ P
        assert close(it.matrices[k], expected), k
    # with a prim path: only that subtree
    assert list(hierusd.instance_transforms(stage, "/World/Ops")) == []


# ----------------------------------------------------------------------------- flatten
def test_flatten_keeps_instancing(features, tmp_path):
    out = tmp_path / "flat.usda"
    rep = hierusd.flatten_stage(features, out)
    assert rep.instances == 4 and rep.made_unique == 0  # 2 rooms + 2 nested seats
    flat = Usd.Stage.Open(str(out))
    assert len(flat.GetPrototypes()) == 2
    assert len(flat.GetRootLayer().subLayerPaths) == 0
    ref = usd_worlds(Usd.Stage.Open(str(features)))
    got = usd_worlds(flat)
    assert list(got) == list(ref) and all(close(got[p], ref[p]) for p in ref)


@pytest.mark.parametrize("ext", [".usda", ".usdc", ".usdz"])
def test_flatten_deinstance_makes_unique_copies(features, tmp_path, ext):
    src_stage = Usd.Stage.Open(str(features))
    out = tmp_path / f"unique{ext}"
    rep = hierusd.flatten_stage(src_stage, out, deinstance=True)
    assert rep.made_unique == 4 and rep.instances == 0
    assert len(src_stage.GetPrototypes()) == 2, "the source stage is not modified"
    flat = Usd.Stage.Open(str(out))
    assert flat.GetPrototypes() == []
    assert not any(p.IsInstanceable() or p.IsInstance() for p in flat.TraverseAll())
    layer = flat.GetRootLayer() if ext != ".usdz" else flat.GetRootLayer()
    for p in ("/World/Hotel/Room_1/Bed/Lamp", "/World/Hotel/Room_2/Seat/Leg"):
        assert layer.GetPrimAtPath(p), f"{p} has its own spec"
    ref = usd_worlds(src_stage)
    got = usd_worlds(flat)
    assert list(got) == list(ref) and all(close(got[p], ref[p]) for p in ref)
    # independent copies: an edit to one former instance touches no other
    flat.GetPrimAtPath("/World/Hotel/Room_1/Bed").GetAttribute("xformOp:translate").Set(Gf.Vec3d(0, 9, 0))
    assert close(usd_worlds(flat)["/World/Hotel/Room_2/Bed"], ref["/World/Hotel/Room_2/Bed"])


def test_flatten_rejects_bad_output_and_leaves_nothing(features, tmp_path):
    with pytest.raises(InputError, match="output must end in one of"):
        hierusd.flatten_stage(features, tmp_path / "out.txt")
    assert list(tmp_path.iterdir()) == []
