"""Traversal orders (the notes' DFS with a matrix stack, BFS), world matrices against XformCache, and `tree`."""
import json
from pathlib import Path

import numpy as np
import pytest

from hierusd.authoring.hierarchy import build_model
from hierusd.inspection.traversal import traverse_bfs, traverse_dfs, traverse_dfs_recursive

MODELS = Path(__file__).resolve().parent.parent / "samples" / "models"
CLASSIC_DFS = ["torso", "head", "leftUpperArm", "leftLowerArm", "rightUpperArm", "rightLowerArm",
               "leftUpperLeg", "leftLowerLeg", "rightUpperLeg", "rightLowerLeg"]
CLASSIC_BFS = ["torso", "head", "leftUpperArm", "rightUpperArm", "leftUpperLeg", "rightUpperLeg",
               "leftLowerArm", "rightLowerArm", "leftLowerLeg", "rightLowerLeg"]


@pytest.fixture(scope="module")
def stages():
    return {n: build_model(MODELS / f"{n}.json") for n in ("humanoid", "car", "hotel", "solar_system", "robot_arm")}


def names(it):
    return [p.GetName() for p, _ in it]


def test_humanoid_orders(stages):
    h = stages["humanoid"]
    assert names(traverse_dfs(h, nodes_only=True)) == CLASSIC_DFS
    assert names(traverse_dfs_recursive(h, nodes_only=True)) == CLASSIC_DFS
    assert names(traverse_bfs(h, nodes_only=True)) == CLASSIC_BFS
    # all prims: each node draws its own geometry (child Geom) before its children
    assert names(traverse_dfs(h))[:4] == ["torso", "Geom", "head", "Geom"]


@pytest.mark.parametrize("name", ["humanoid", "car", "hotel", "solar_system", "robot_arm"])
def test_recursive_and_stack_dfs_identical_and_match_xformcache(stages, name):
    from pxr import Usd, UsdGeom

    stage = stages[name]
    for time in (None, 30.0):
        a = list(traverse_dfs(stage, time=time))
        b = list(traverse_dfs_recursive(stage, time=time))
        assert [p.GetPath() for p, _ in a] == [p.GetPath() for p, _ in b]
        assert all(np.array_equal(ma, mb) for (_, ma), (_, mb) in zip(a, b))
        # the same prims as USD's own pre-order range through instance proxies
        rng = [p.GetPath() for p in Usd.PrimRange.Stage(stage, Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate))]
        assert [p.GetPath() for p, _ in a] == rng
        bfs = list(traverse_bfs(stage, time=time))
        assert sorted(str(p.GetPath()) for p, _ in bfs) == sorted(str(p) for p in rng)
        cache = UsdGeom.XformCache(Usd.TimeCode.Default() if time is None else Usd.TimeCode(time))
        for prim, m in a + bfs:
            np.testing.assert_allclose(m, np.array(cache.GetLocalToWorldTransform(prim)).T, atol=1e-9, rtol=0)


def test_traversal_goes_through_instance_proxies(stages):
    hotel = stages["hotel"]
    beds = [p for p, _ in traverse_dfs(hotel) if p.GetName() == "Bed"]
    assert len(beds) == 200 and all(p.IsInstanceProxy() for p in beds)
    levels = [p.GetPath().pathElementCount for p, _ in traverse_bfs(hotel)]
    assert levels == sorted(levels)  # breadth-first: level by level


def test_start_at_a_prim_and_max_depth(stages):
    from pxr import UsdGeom

    arm = stages["robot_arm"]
    lower = arm.GetPrimAtPath("/Arm/Lower")
    got = list(traverse_dfs(lower, nodes_only=True))
    assert [str(p.GetPath()) for p, _ in got] == ["/Arm/Lower", "/Arm/Lower/Upper"]
    np.testing.assert_allclose(got[1][1], np.array(UsdGeom.XformCache().GetLocalToWorldTransform(
        arm.GetPrimAtPath("/Arm/Lower/Upper"))).T, atol=1e-12)
    assert names(traverse_dfs(stages["humanoid"], max_depth=1, nodes_only=True)) == ["torso", "head", "leftUpperArm",
                                                                                  "rightUpperArm", "leftUpperLeg",
                                                                                  "rightUpperLeg"]


def test_tree_cli_text(tmp_path, cli):
    path = tmp_path / "arm.usda"
    build_model(MODELS / "robot_arm.json", path)
    cli("pose", path, "--set", "phi=-45", "--in-place")
    code, out, err = cli("tree", path)
    assert code == 0, err
    assert out == (
        "Arm  Xform  kind=component  dof theta=0 [-180, 180]\n"
        "  Geom  Cube\n"
        "  Lower  Xform  dof phi=-45 [-180, 180]\n"
        "    Geom  Cube\n"
        "    Upper  Xform  dof psi=0 [-180, 180]\n"
        "      Geom  Cube\n")


def test_tree_cli_bfs_depth_json(tmp_path, cli):
    path = tmp_path / "car.usda"
    build_model(MODELS / "car.json", path)
    code, out, _ = cli("tree", path, "--order", "bfs", "--depth", "1", "--time", "48")
    assert code == 0
    assert out.splitlines()[:3] == ["Car  Xform  kind=component  dof drive=10 [-inf, inf]", "  Chassis  Xform",
                                    "  WheelFL  Xform  instance of /__Prototype_1  dof spinFL=-1432.39 [-inf, inf] "
                                    "driven by drive x -143.239"]
    assert out.splitlines()[-2:] == ["prototype /__Prototype_1: 4 instances", "class /Symbols"]
    code, out, _ = cli("tree", path, "--json")
    doc = json.loads(out)
    wheel = next(p for p in doc["prims"] if p["path"] == "/Car/WheelFL")
    assert wheel["instance"] and wheel["prototype"] == "/__Prototype_1"
    assert wheel["dofs"][0]["drivenBy"] == "drive" and wheel["dofs"][0]["lower"] is None
    proxies = [p for p in doc["prims"] if p["proxy"]]
    assert len(proxies) == 4 * 4 and all(p["path"].startswith("/Car/Wheel") for p in proxies)
    code, _, err = cli("tree", path, "--depth", "-1")
    assert code == 2 and "must be a whole number >= 0" in err
