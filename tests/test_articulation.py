"""Poses and animation: limits, clamping, pose files, time samples in unwrapped degrees, driven wheels."""
import json
import math
from pathlib import Path

import numpy as np
import pytest

from hierusd.geometry import xforms
from hierusd.authoring.articulation import animate, load_pose, read_pose, save_pose, set_pose, stage_dofs
from hierusd.errors import InputError
from hierusd.authoring.hierarchy import build_model

MODELS = Path(__file__).resolve().parent.parent / "samples" / "models"


def world(stage, path, time=None):
    from pxr import Usd, UsdGeom

    t = Usd.TimeCode.Default() if time is None else Usd.TimeCode(time)
    return np.array(UsdGeom.XformCache(t).GetLocalToWorldTransform(stage.GetPrimAtPath(path))).T


@pytest.fixture
def arm_file(tmp_path):
    path = tmp_path / "arm.usda"
    build_model(MODELS / "robot_arm.json", path)
    return path


def test_stage_dofs_read_from_the_schema(arm_file):
    from pxr import Usd

    dofs = stage_dofs(Usd.Stage.Open(str(arm_file)))
    assert list(dofs) == ["theta", "phi", "psi"]
    d = dofs["phi"]
    assert (d.prim_path, d.op, d.type, d.axis, d.lower, d.upper, d.default, d.driven_by) == (
        "/Arm/Lower", "xformOp:rotateZ", "revolute", "Z", -180.0, 180.0, 0.0, None)


def test_set_and_read_pose(arm_file):
    from pxr import Usd

    stage = Usd.Stage.Open(str(arm_file))
    assert set_pose(stage, {"theta": 30, "phi": -45}) == {"theta": 30.0, "phi": -45.0}
    assert read_pose(stage) == {"theta": 30.0, "phi": -45.0, "psi": 0.0}
    assert stage.GetPrimAtPath("/Arm").GetAttribute("xformOp:rotateY").Get() == 30
    set_pose(stage, {"psi": 12.5}, time=10)
    assert read_pose(stage, 10)["psi"] == 12.5
    assert read_pose(stage)["psi"] == 0.0  # the default value is untouched


def test_limits_error_and_clamp(arm_file):
    from pxr import Usd

    stage = Usd.Stage.Open(str(arm_file))
    with pytest.raises(InputError) as exc:
        set_pose(stage, {"theta": 10, "phi": 200})
    assert exc.value.message == "DOF 'phi' = 200 is outside its limits [-180, 180]"
    assert exc.value.where == "</Arm/Lower>"
    assert read_pose(stage)["theta"] == 0  # nothing written
    msgs = []
    assert set_pose(stage, {"phi": 200}, clamp=True, on_warning=msgs.append) == {"phi": 180.0}
    assert msgs == ["DOF 'phi' = 200 clamped to 180 (limits [-180, 180])"]
    with pytest.raises(InputError, match=r"unknown DOF 'thet' \(known: phi, psi, theta\)"):
        set_pose(stage, {"thet": 1})
    with pytest.raises(InputError, match="must be finite"):
        set_pose(stage, {"phi": math.nan})


def test_cli_pose_writes_and_reports(arm_file, tmp_path, cli):
    out = tmp_path / "posed.usda"
    code, stdout, err = cli("pose", arm_file, "--set", "theta=30", "--set", "phi=-45", "-o", out,
                            "--save-pose", tmp_path / "p.json")
    assert code == 0, err
    assert stdout == "theta = 30\nphi = -45\npsi = 0\n"
    from pxr import Usd

    assert read_pose(Usd.Stage.Open(str(out))) == {"theta": 30, "phi": -45, "psi": 0}
    assert read_pose(Usd.Stage.Open(str(arm_file)))["theta"] == 0  # the source is untouched
    assert json.loads((tmp_path / "p.json").read_text()) == {
        "hierusd_pose": 1, "time": None, "values": {"theta": 30.0, "phi": -45.0, "psi": 0.0}}
    # load it back onto the original, in place, overriding one value
    code, stdout, _ = cli("pose", arm_file, "--pose", tmp_path / "p.json", "--set", "psi=5", "--in-place")
    assert code == 0 and stdout == "theta = 30\nphi = -45\npsi = 5\n"
    assert read_pose(Usd.Stage.Open(str(arm_file))) == {"theta": 30, "phi": -45, "psi": 5}


def test_cli_pose_errors_write_nothing(arm_file, tmp_path, cli):
    out = tmp_path / "posed.usda"
    out.write_text("old")
    before = arm_file.read_bytes()
    code, stdout, err = cli("pose", arm_file, "--set", "phi=200", "-o", out)
    assert (code, stdout) == (2, "")
    assert err == f"hierusd pose: error: {arm_file}:</Arm/Lower>: DOF 'phi' = 200 is outside its limits [-180, 180]\n"
    code, stdout, err = cli("pose", arm_file, "--set", "thet=1", "--in-place", "--save-pose", tmp_path / "p.json")
    assert (code, stdout) == (2, "")
    assert err == f"hierusd pose: error: {arm_file}: unknown DOF 'thet' (known: phi, psi, theta)\n"
    assert out.read_text() == "old" and arm_file.read_bytes() == before and not (tmp_path / "p.json").exists()
    code, _, err = cli("pose", arm_file, "--set", "phi")
    assert code == 2 and "expected NAME=VALUE, got 'phi'" in err
    code, stdout, err = cli("pose", arm_file, "--set", "phi=200", "--clamp", "-o", out)
    assert code == 0 and err.startswith("hierusd pose: warning: DOF 'phi' = 200 clamped to 180 (limits [-180, 180])\n")
    assert "phi = 180\n" in stdout


def test_pose_files(tmp_path):
    p = save_pose(tmp_path / "a.json", {"x": 1, "y": -2.5})
    assert load_pose(p) == {"x": 1.0, "y": -2.5}
    (tmp_path / "b.json").write_text('{"x": 3}')
    assert load_pose(tmp_path / "b.json") == {"x": 3.0}
    (tmp_path / "c.json").write_text('{"values": {"x": "three"}}')
    with pytest.raises(InputError) as exc:
        load_pose(tmp_path / "c.json")
    assert str(exc.value) == f"{tmp_path / 'c.json'}:#/values/x: DOF 'x': value 'three' is not a number"


def test_rotate_zero_to_360_is_180_at_the_middle(tmp_path, cli):
    src = tmp_path / "solar.usda"
    build_model(MODELS / "solar_system.json", src, animate=False)
    out = tmp_path / "anim.usda"
    code, stdout, err = cli("animate", src, "--key", "0:earthYear=0", "--key", "48:earthYear=360", "-o", out,
                            "--fps", "24")
    assert code == 0, err
    assert stdout == "earthYear: 0:0, 48:360\n"
    from pxr import Usd

    stage = Usd.Stage.Open(str(out))
    attr = stage.GetPrimAtPath("/Sun/EarthOrbit").GetAttribute("xformOp:rotateY")
    assert attr.GetTypeName() == "double" and attr.GetTimeSamples() == [0.0, 48.0]
    assert attr.Get(24) == pytest.approx(180.0, abs=1e-12)
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode(), stage.GetTimeCodesPerSecond()) == (0, 48, 24)
    # the earth went half way round: from (8, 0, 0) to (-8, 0, 0), through its parent's rotation
    np.testing.assert_allclose(world(stage, "/Sun/EarthOrbit/Earth", 24)[:3, 3], (-8, 0, 0), atol=1e-9)
    np.testing.assert_allclose(world(stage, "/Sun/EarthOrbit/Earth", 12)[:3, 3], (0, 0, -8), atol=1e-9)


def test_animate_limits_and_unknown(arm_file, tmp_path, cli):
    out = tmp_path / "o.usda"
    code, _, err = cli("animate", arm_file, "--key", "0:theta=0", "--key", "48:theta=360", "-o", out)
    assert code == 2 and not out.exists()
    assert err == (f"hierusd animate: error: {arm_file}:</Arm>: DOF 'theta' = 360 at time 48 is outside its "
                   "limits [-180, 180]\n")
    code, _, err = cli("animate", arm_file, "--key", "0:nope=0", "-o", out)
    assert code == 2 and "unknown DOF 'nope'" in err and not out.exists()


def test_solar_system_orbits_through_parents():
    stage = build_model(MODELS / "solar_system.json")
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (0, 240)
    for t in (0, 37.5, 120, 240):
        pose = read_pose(stage, t)
        expect = (xforms.rotate_y(pose["earthYear"]) @ xforms.translate((8, 0, 0))
                  @ xforms.rotate_y(pose["moonMonth"]) @ xforms.translate((1.6, 0, 0)))
        np.testing.assert_allclose(world(stage, "/Sun/EarthOrbit/Earth/MoonOrbit/Moon", t), expect, atol=1e-9)
    # unwrapped: the moon's month angle keeps growing past 360
    assert read_pose(stage, 240)["moonMonth"] == 4813.0


def test_car_wheels_spin_from_travel():
    stage = build_model(MODELS / "car.json")
    dofs = stage_dofs(stage)
    radius = 0.4
    for w in ("spinFL", "spinFR", "spinRL", "spinRR"):
        assert dofs[w].driven_by == "drive"
        assert dofs[w].gain == pytest.approx(-180 / (math.pi * radius), rel=1e-15)
    travel = stage.GetPrimAtPath("/Car").GetAttribute("xformOp:translate:travel")
    spin = stage.GetPrimAtPath("/Car/WheelFL").GetAttribute("xformOp:rotateZ")
    assert travel.GetTimeSamples() == spin.GetTimeSamples() == [0.0, 96.0]
    for t in (0, 13.7, 48, 96):
        d = travel.Get(t)[0]
        assert d == pytest.approx(5.0 * t / 24, abs=1e-12)  # speed 5 units/s at 24 fps
        # angle = distance / radius (in degrees), negative about +Z for +X travel
        assert spin.Get(t) == pytest.approx(-math.degrees(d / radius), abs=1e-9)
    # the wheel really rolls: the contact point's world velocity is ~0
    w0 = world(stage, "/Car/WheelFL", 50)
    bottom = w0[:, 3] - np.array([0, radius, 0, 0])  # the wheel point touching the ground at t=50
    material = np.linalg.inv(w0) @ bottom
    hub_moved = np.linalg.norm(world(stage, "/Car/WheelFL", 50.001)[:3, 3] - w0[:3, 3])
    contact_moved = np.linalg.norm(world(stage, "/Car/WheelFL", 50.001) @ material - bottom)
    assert hub_moved == pytest.approx(5.0 * 0.001 / 24, rel=1e-6)
    assert contact_moved < 1e-3 * hub_moved  # rolls, does not slip
    # driven DOFs cannot be set directly; setting the driver moves them
    with pytest.raises(InputError, match=r"DOF 'spinFL' is driven by 'drive' \(gain -143.239\); set 'drive' instead"):
        set_pose(stage, {"spinFL": 10})
    msgs = []
    written = set_pose(stage, {"drive": 2 * math.pi * radius}, on_warning=msgs.append)  # one revolution
    assert written["spinRR"] == pytest.approx(-360.0, abs=1e-9)
    assert msgs[0] == ("DOF 'drive' is animated (2 time samples): the default value set here only shows where "
                       "no time is asked for; give a time to change a frame")
    assert len(msgs) == 1  # not repeated for the four driven wheels


def test_cli_animate_car_keys_drive_the_wheels(tmp_path, cli):
    src = tmp_path / "car.usda"
    build_model(MODELS / "car.json", src, animate=False)
    code, stdout, err = cli("animate", src, "--key", "0:drive=0", "--key", "48:drive=10", "--in-place", "--json")
    assert code == 0, err
    doc = json.loads(stdout)
    assert doc["samples"]["drive"] == [[0, 0], [48, 10]]
    assert doc["samples"]["spinFL"][1][1] == pytest.approx(-math.degrees(10 / 0.4))
    assert (doc["start"], doc["end"], doc["fps"]) == (0, 48, 24)
