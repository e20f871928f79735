"""Turntables: frame names, orbit framing against USD, the camera overlay, outputs, determinism."""
import json
import math
from pathlib import Path

import numpy as np
import pytest

from hierusd import InputError
from hierusd.turntable.plan import TurntableOptions, frame_names

from _stages import make_stage

# ------------------------------------------------------------------------------ frame names


def test_frame_names():
    assert frame_names("{name}.####.png", "chair", 3) == ["chair.0001.png", "chair.0002.png", "chair.0003.png"]
    assert frame_names("tt_##.exr", "x", 2, start_frame=0) == ["tt_00.exr", "tt_01.exr"]
    assert frame_names("turntable.#.png", "x", 9)[-1] == "turntable.9.png"


@pytest.mark.parametrize("pattern, frames, message", [
    ("turntable.##.png", 100, "turntable.##.png: 2 '#' cannot number frame 100 of --frames 100 "
                              "(need 3: turntable.###.png)"),
    ("turntable.png", 4, "turntable.png: frame pattern needs exactly one run of '#' for the frame number, "
                         "e.g. turntable.####.png (found 0)"),
    ("t.##.#.png", 4, "t.##.#.png: frame pattern needs exactly one run of '#' for the frame number, "
                      "e.g. turntable.####.png (found 2)"),
    ("t.####.jpg", 4, "t.####.jpg: frames must be .png or .exr, got '.jpg'"),
    ("sub/t.####.png", 4, "sub/t.####.png: frame pattern must be a file name without a folder "
                          "(use -o DIR for the folder)"),
    ("{asset}.####.png", 4, "{asset}.####.png: the only placeholder allowed is {name}"),
])
def test_frame_names_rejects(pattern, frames, message):
    with pytest.raises(InputError) as e:
        frame_names(pattern, "x", frames)
    assert str(e.value) == f"--pattern: {message}"


def test_options_validate_before_rendering():
    with pytest.raises(InputError, match="cannot number frame 10"):
        TurntableOptions(frames=10, pattern="a.#.png")
    with pytest.raises(InputError, match="--elevation must be between -89 and 89"):
        TurntableOptions(elevation=90)
    with pytest.raises(InputError, match="--time and --animate exclude each other"):
        TurntableOptions(time=3, animate=True)
    with pytest.raises(InputError, match="--update-golden needs --golden"):
        TurntableOptions(update_golden=True)
    o = TurntableOptions(frames=4, size=(64, 32), fmt="exr")
    assert o.resolved_pattern == "{name}.####.exr"
    assert TurntableOptions.from_dict(o.to_dict()) == o


def test_cli_rejects_bad_pattern_before_rendering(cli, tmp_path):
    out = tmp_path / "out"
    code, so, se = cli("turntable", "nothing.usda", "-o", out, "--frames", "120", "--pattern", "t.##.png")
    assert code == 2 and so == ""
    assert se == ("hierusd turntable: error: --pattern: t.##.png: 2 '#' cannot number frame 120 of --frames 120 "
                  "(need 3: t.###.png)\n")
    assert not out.exists()
    code, so, se = cli("turntable", "nothing.usda", "-o", out, "--shard", "4/3")
    assert code == 2 and se == "hierusd turntable: error: --shard: shard K/N needs 1 <= K <= N, got '4/3'\n"
    code, so, se = cli("turntable", "-o", out)
    assert code == 2 and "no stages given" in se
    assert not out.exists()


# ------------------------------------------------------------------------------ stages for the tests


@pytest.mark.parametrize("up_axis", ["Y", "Z"])
def test_camera_overlay_frames_the_bound_on_every_frame(tmp_path, up_axis):
    from pxr import Gf, Usd, UsdGeom

    from hierusd.usd.stageio import open_stage
    from hierusd.turntable.render import orbit
    from hierusd.turntable.overlay import CAMERA_PRIM, world_bound, write_camera_layer
    from hierusd.usd.gf import from_gf

    asset = make_stage(tmp_path / "asset.usda", up_axis)
    before = asset.read_bytes()
    opts = TurntableOptions(frames=8, elevation=25, size=(96, 64))
    stage = open_stage(asset)
    bounds = world_bound(stage, [None], str(asset))
    rng = UsdGeom.BBoxCache(Usd.TimeCode.Default(), ["default", "render"]).ComputeWorldBound(
        stage.GetPseudoRoot()).ComputeAlignedRange()
    np.testing.assert_allclose(bounds, [rng.GetMin(), rng.GetMax()], atol=1e-12)
    cams = orbit(bounds, up_axis, opts)
    out = tmp_path / "tt" / "asset.turntable.usda"
    write_camera_layer(out, asset, cams, [1.0 * n for n in range(1, 9)], up_axis=up_axis, meters_per_unit=1.0,
                       frame_numbers=range(1, 9), asset_times=[None] * 8, default_prim="World")
    assert asset.read_bytes() == before  # the asset is never modified

    over = Usd.Stage.Open(str(out))
    assert over.GetPrimAtPath("/World/Box").IsValid()  # the asset composes under the overlay
    assert UsdGeom.GetStageUpAxis(over) == up_axis
    assert over.GetRootLayer().subLayerPaths[0] == "../asset.usda"
    gcam = UsdGeom.Camera(over.GetPrimAtPath(CAMERA_PRIM))
    centre = (bounds[0] + bounds[1]) / 2
    corners = [Gf.Vec3d(x, y, z) for x in bounds[:, 0] for y in bounds[:, 1] for z in bounds[:, 2]]
    up = np.eye(3)[1 if up_axis == "Y" else 2]
    dists = []
    for i, cam in enumerate(cams):
        t = float(i + 1)
        m = from_gf(UsdGeom.XformCache(t).GetLocalToWorldTransform(gcam.GetPrim()))
        np.testing.assert_allclose(m, cam.to_world, atol=1e-9)  # USD composes exactly our camera
        gf = gcam.GetCamera(t)
        fr = gf.frustum
        assert all(fr.Intersects(c) for c in corners), f"frame {i + 1}: bound not fully in view"
        near, far = gf.clippingRange.min, gf.clippingRange.max
        # looks at the bound centre, orbits the up axis at a fixed height and distance
        fwd = -m[:3, 2]
        to_c = centre - m[:3, 3]
        assert np.allclose(np.cross(fwd, to_c / np.linalg.norm(to_c)), 0, atol=1e-9)
        assert np.isclose(np.dot(m[:3, 3] - centre, up) / np.linalg.norm(to_c), math.sin(math.radians(25)))
        assert np.dot(m[:3, 1], up) > 0  # the camera's up points up the stage's up axis
        dists.append(np.linalg.norm(to_c))
        assert near < np.linalg.norm(to_c) - np.linalg.norm(bounds[1] - centre) and far > dists[-1]
    assert np.allclose(dists, dists[0])
    # azimuth advances by 360/8 about the up axis
    p0, p1 = cams[0].to_world[:3, 3] - centre, cams[1].to_world[:3, 3] - centre
    flat0, flat1 = p0 - np.dot(p0, up) * up, p1 - np.dot(p1, up) * up
    cosang = np.dot(flat0, flat1) / np.linalg.norm(flat0) / np.linalg.norm(flat1)
    assert np.isclose(cosang, math.cos(math.radians(45)))


# ------------------------------------------------------------------------------ outputs


def test_turntable_outputs_gif_sheet_record(tmp_path):
    from hierusd import read_image
    from hierusd.images.imageio import read_metadata
    from hierusd.turntable.render import render_turntable

    asset = make_stage(tmp_path / "toy.usda", "Y")
    res = render_turntable(asset, tmp_path / "tt", frames=4, size=(64, 48), gif=True, webp=True, sheet=True)
    assert res.rendered == 4 and res.kept == 0 and res.passed
    assert [Path(p).name for p in res.frames] == [f"toy.000{i}.png" for i in range(1, 5)]
    frames = [read_image(p) for p in res.frames]
    assert all(f.shape == (48, 64, 4) for f in frames)
    assert read_metadata(res.frames[2])["hierusd:frame"] == "3"
    assert read_metadata(res.frames[2])["hierusd:turntable_key"] == res.key
    # every view shows the asset (something other than the background) and views differ
    bg = frames[0][0, 0]
    for f in frames:
        fg = np.any(np.abs(f - bg) > 0.02, axis=2)
        assert 0.05 < fg.mean() < 0.9
        assert not fg[0].any() and not fg[-1].any() and not fg[:, 0].any() and not fg[:, -1].any()  # in view
    assert not np.array_equal(frames[0], frames[1])
    # the GIF holds the 4 frames in order, the sheet a labelled 2 x 2 grid
    import OpenImageIO as oiio

    gif = oiio.ImageInput.open(res.outputs["gif"])
    n = 0
    while gif.seek_subimage(n, 0):
        assert (gif.spec().width, gif.spec().height) == (64, 48)
        n += 1
    gif.close()
    assert n == 4
    # the WebP holds the very frames, lossless (decoded by libwebp through Pillow)
    from PIL import Image

    with Image.open(res.outputs["webp"]) as im:
        assert im.n_frames == 4
        for k, p in enumerate(res.frames):
            im.seek(k)
            assert np.array_equal(np.asarray(im.convert("RGBA")), np.round(read_image(p) * 255).astype(np.uint8))
    sheet = read_image(res.outputs["sheet"])
    assert sheet.shape == (2 * 48 + 3 * 4, 2 * 64 + 3 * 4, 4)
    small = render_turntable(asset, tmp_path / "tt2", frames=4, size=(64, 48), sheet=True, sheet_tile=32)
    tiny = read_image(small.outputs["sheet"])
    assert tiny.shape == (2 * 24 + 3 * 4, 2 * 32 + 3 * 4, 4)  # tiles scaled down by 2
    from hierusd.images.srgb import srgb_decode
    from hierusd.images.srgb import srgb_encode

    block = srgb_decode(np.round(frames[1][:2, 20:22, :3] * 255).astype(np.uint8)).mean(axis=(0, 1))
    assert np.array_equal(np.round(tiny[4, 4 + 32 + 4 + 10, :3] * 255), srgb_encode(block))  # linear box filter
    record = json.loads(Path(res.outputs["record"]).read_text())
    assert record["frames"] == list(res.frames) and record["key"] == res.key
    assert record["camera"]["times"] == [1.0, 2.0, 3.0, 4.0]


def test_golden_update_pass_fail(cli, tmp_path):
    import xml.etree.ElementTree as ET

    from hierusd import read_image, write_image

    assets = tmp_path / "assets"
    assets.mkdir()
    make_stage(assets / "toy.usda", "Y")
    make_stage(assets / "pot.usda", "Z")
    golden = tmp_path / "golden"
    base = ("turntable", str(assets / "*.usda"), "-o", tmp_path / "out", "--frames", "4", "--size", "48x48")
    code, out, err = cli(*base, "--golden", golden)
    assert code == 2 and err == f"hierusd turntable: error: {golden}: golden folder does not exist " \
                                 f"(create it with --update-golden)\n"
    code, out, err = cli(*base, "--golden", golden, "--update-golden")
    assert code == 0, err
    assert sorted(p.relative_to(golden).as_posix() for p in golden.rglob("*.png")) == \
        [f"{n}/{n}.000{i}.png" for n in ("pot", "toy") for i in range(1, 5)]
    code, out, err = cli(*base, "--golden", golden, "--json")
    doc = json.loads(out)
    assert code == 0 and doc["summary"]["golden_checks"] == 8 and doc["summary"]["golden_failed"] == 0
    # spoil one golden: paint a block that covers 1.7 % of the pixels
    g = golden / "toy" / "toy.0003.png"
    img = np.round(read_image(g) * 255).astype(np.uint8)
    img[10:16, 10:16, :3] = 255
    write_image(g, img)
    junit = tmp_path / "r.xml"
    code, out, err = cli(*base, "--golden", golden, "--junit", junit, "--json")
    assert code == 1
    doc = json.loads(out)
    toy = [a for a in doc["assets"] if a["name"] == "toy"][0]
    assert toy["status"] == "golden-failed"
    bad = [c for c in toy["golden"] if c["status"] == "fail"]
    assert [c["frame"] for c in bad] == [3] and bad[0]["fail_percent"] == pytest.approx(100 * 36 / 48 ** 2)
    diff = Path(bad[0]["diff"])
    assert diff.name == "toy.0003.diff.png"
    d = read_image(diff)
    assert d[12, 12].max() > 0.3 and d[30:, 30:].max() == 0  # the block, nothing else
    assert f"hierusd turntable: error: {tmp_path / 'out' / 'toy' / 'toy.0003.png'}: 36 of 2304 pixels differ" in err
    cases = ET.parse(junit).getroot().find("testsuite")
    assert cases.get("tests") == "10" and cases.get("failures") == "1"
    failed = [c.get("name") for c in cases.iter("testcase") if c.find("failure") is not None]
    assert failed == ["golden frame 3"]
    # looser thresholds accept it; the stale diff image goes away
    code, out, err = cli(*base, "--golden", golden, "--failpercent", "2", "--hardfail", "1")
    assert code == 0 and not diff.exists()


def test_animate_plays_the_time_range_while_turning(tmp_path):
    from pxr import Gf, Usd, UsdGeom

    from hierusd import read_image
    from hierusd.turntable.render import render_turntable
    from hierusd.turntable.overlay import CAMERA_PRIM

    asset = make_stage(tmp_path / "hop.usda", "Y", animated=True)  # the ball rises over time codes 1..9
    res = render_turntable(asset, tmp_path / "tt", frames=5, size=(64, 64), animate=True)
    over = Usd.Stage.Open(res.outputs["camera"])
    data = over.GetRootLayer().customLayerData["hierusd"]
    assert list(data["cameraTimes"]) == [1.0, 3.0, 5.0, 7.0, 9.0]
    assert list(data["assetTimes"]) == ["1.0", "3.0", "5.0", "7.0", "9.0"]
    cam = UsdGeom.Camera(over.GetPrimAtPath(CAMERA_PRIM))
    rows = []
    for i, t in enumerate(data["cameraTimes"]):
        # at its own time, everything of the asset is inside that frame's frustum
        rng = UsdGeom.BBoxCache(Usd.TimeCode(t), ["default", "render"]).ComputeWorldBound(
            over.GetPrimAtPath("/World")).ComputeAlignedRange()
        lo, hi = rng.GetMin(), rng.GetMax()
        fr = cam.GetCamera(Usd.TimeCode(t)).frustum
        assert all(fr.Intersects(Gf.Vec3d(x, y, z)) for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                   for z in (lo[2], hi[2]))
        img = read_image(res.frames[i])
        blue = (img[..., 2] > img[..., 0] + 0.2) & (img[..., 2] > img[..., 1] + 0.2)
        assert blue.sum() > 5
        rows.append(np.nonzero(blue)[0].mean())
    assert all(a > b for a, b in zip(rows, rows[1:])), rows  # the ball climbs in the picture
    with pytest.raises(InputError, match="--animate needs a stage with a time range"):
        render_turntable(make_stage(tmp_path / "still.usda"), tmp_path / "tt2", frames=2, size=(16, 16),
                         animate=True)


def test_exr_frames_and_time(tmp_path):
    from hierusd import read_image
    from hierusd.images.imageio import read_metadata
    from hierusd.turntable.render import render_turntable

    asset = make_stage(tmp_path / "hop.usda", "Z", animated=True)
    a = render_turntable(asset, tmp_path / "a", frames=2, size=(32, 32), fmt="exr", time=1)
    b = render_turntable(asset, tmp_path / "b", frames=2, size=(32, 32), fmt="exr", time=9)
    assert [Path(p).name for p in a.frames] == ["hop.0001.exr", "hop.0002.exr"]
    fa, fb = read_image(a.frames[0]), read_image(b.frames[0])
    assert fa.dtype == np.float32 and fa.shape == (32, 32, 4)
    assert not np.array_equal(fa, fb)  # --time picks the pose
    assert a.key != b.key and read_metadata(a.frames[1])["hierusd:turntable_key"] == a.key
    again = render_turntable(asset, tmp_path / "a", frames=2, size=(32, 32), fmt="exr", time=1, resume=True)
    assert (again.rendered, again.kept) == (0, 2)


def test_samples_match_committed_goldens(cli, tmp_path):
    """The batch path CI uses, on the samples, against tests/golden/turntable (make_goldens.py)."""
    import importlib.util
    import xml.etree.ElementTree as ET

    here = Path(__file__).resolve().parent / "golden" / "turntable"
    spec = importlib.util.spec_from_file_location("make_goldens", here / "make_goldens.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    stages = mod.sample_stages(tmp_path / "built")
    junit = tmp_path / "report.xml"
    code, out, err = cli("turntable", *stages, "-o", tmp_path / "out", *mod.OPTIONS, "--golden", here,
                         "--jobs", "2", "--junit", junit, "--sheet")
    assert code == 0, err
    suite = ET.parse(junit).getroot().find("testsuite")
    assert (suite.get("tests"), suite.get("failures"), suite.get("errors")) == ("10", "0", "0")


@pytest.mark.parametrize("up_axis", ["Y", "Z"])
def test_camera_layer_reproduces_every_frame_with_hierusd_render(cli, tmp_path, up_axis):
    """The overlay is the real camera: `hierusd render NAME.turntable.usda --camera ... --time N` = frame N."""
    from hierusd import read_image
    from hierusd.turntable.render import render_turntable
    from hierusd.turntable.overlay import CAMERA_PRIM

    asset = make_stage(tmp_path / "toy.usda", up_axis)
    res = render_turntable(asset, tmp_path / "tt", frames=3, size=(80, 60))
    for i, frame in enumerate(res.frames, 1):
        out = tmp_path / f"r{i}.png"
        code, so, se = cli("render", res.outputs["camera"], "--camera", CAMERA_PRIM, "--time", i, "--size", "80x60",
                           "-o", out)
        assert code == 0, se
        assert np.array_equal(read_image(out), read_image(frame)), f"frame {i}"


def test_time_samples_only_stage_turns_at_its_start_time_code(cli, tmp_path):
    """Like `hierusd render`: without --time a stage with a time range is shown at its startTimeCode."""
    from pxr import Usd

    from hierusd import read_image
    from hierusd.images.imageio import read_metadata

    stage = Path(__file__).resolve().parent.parent / "samples" / "stages" / "pointinstancer.usda"
    st = Usd.Stage.Open(str(stage))
    assert st.HasAuthoredTimeCodeRange() and st.GetStartTimeCode() == 1.0  # positions only as time samples
    out = tmp_path / "auto"
    code, so, se = cli("turntable", stage, "-o", out, "--frames", "2", "--size", "48x48", "-q")
    assert (code, se) == (0, ""), se
    assert so == f"pointinstancer\tok\t{out / 'pointinstancer'}\n"
    rec = json.loads((out / "pointinstancer" / "pointinstancer.turntable.json").read_text())
    assert (rec["time"], rec["time_source"], rec["options"]["time"]) == (1.0, "startTimeCode", 1.0)
    over = Usd.Stage.Open(rec["camera"]["layer"])
    assert list(over.GetRootLayer().customLayerData["hierusd"]["assetTimes"]) == ["1.0", "1.0"]
    frame = out / "pointinstancer" / "pointinstancer.0001.png"
    img = read_image(frame)
    assert np.any(np.abs(img - img[0, 0]) > 0.02, axis=2).mean() > 0.02  # the instances are drawn
    # the resume key holds the resolved time: --time 1 is the same turntable, kept as it is
    code, so, se = cli("turntable", stage, "-o", out, "--frames", "2", "--size", "48x48", "--time", "1",
                       "--resume", "--json", "-q")
    assert code == 0 and json.loads(so)["summary"]["kept"] == 2
    assert read_metadata(frame)["hierusd:turntable_key"] == rec["key"]
    # --time 2 is another picture and another key; --time default still means the unanimated values
    code, so, se = cli("turntable", stage, "-o", tmp_path / "t2", "--frames", "2", "--size", "48x48", "--time", "2",
                       "-q")
    assert code == 0, se
    rec2 = json.loads((tmp_path / "t2" / "pointinstancer" / "pointinstancer.turntable.json").read_text())
    assert (rec2["time"], rec2["time_source"]) == (2.0, "--time") and rec2["key"] != rec["key"]
    code, so, se = cli("turntable", stage, "-o", tmp_path / "d", "--frames", "2", "--size", "48x48", "--time",
                       "default")
    assert code == 0  # nothing to draw at the default time: said and skipped, not a failure of the run
    assert "hierusd turntable: warning: " + f"{stage}: nothing to render: the stage has no geometry with a bound; " \
           "skipped\n" in se
    assert so == f"pointinstancer\tskipped\t{tmp_path / 'd' / 'pointinstancer'}\n"
    assert [p for p in (tmp_path / "d").rglob("*") if p.is_file()] == []
    code, so, se = cli("turntable", stage, "-o", tmp_path / "e", "--time", "soon", "-q")
    assert (code, se) == (2, "hierusd turntable: error: --time: time must be a number or 'default', got 'soon'\n")
    with pytest.raises(InputError, match="--time must be a number, None"):
        TurntableOptions(time="later")
    assert TurntableOptions(animate=True).time == "auto"  # the default time is ignored while animating


def test_output_that_is_a_file_is_one_line_before_rendering(cli, tmp_path):
    from hierusd.turntable.render import render_turntable

    asset = make_stage(tmp_path / "toy.usda")
    blocker = tmp_path / "somefile"
    blocker.write_text("not a folder")
    code, so, se = cli("turntable", asset, "-o", blocker, "--frames", "2", "--size", "16x16")
    assert (code, so, se) == (2, "", f"hierusd turntable: error: {blocker}: is a file, not a folder\n")
    code, so, se = cli("turntable", asset, "-o", blocker / "sub", "--frames", "2", "--size", "16x16")
    assert (code, so) == (2, "")
    assert se == (f"hierusd turntable: error: {blocker / 'sub'}: cannot make the folder: {blocker} is a file, "
                  f"not a folder\n")
    code, so, se = cli("turntable", asset, "-o", tmp_path / "out", "--frames", "2", "--size", "16x16",
                       "--golden", blocker, "--update-golden")
    golden_is_file = f"hierusd turntable: error: {blocker}: is a file, not a folder (--golden DIR)\n"
    assert (code, so, se) == (2, "", golden_is_file)
    code, so, se = cli("turntable", asset, "-o", tmp_path / "out", "--frames", "2", "--size", "16x16",
                       "--golden", blocker)
    assert (code, so, se) == (2, "", golden_is_file)
    assert blocker.read_text() == "not a folder"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["somefile", "toy.usda"]  # nothing rendered
    with pytest.raises(InputError, match="is a file, not a folder"):
        render_turntable(asset, blocker, frames=1, size=(8, 8))


def test_output_is_spelled_output_and_the_old_out_still_works(cli, tmp_path):
    asset = make_stage(tmp_path / "toy.usda")
    code, so, _ = cli("turntable", "--help")
    assert code == 0 and ("-o DIR, --output DIR" in so or "-o, --output DIR" in so)  # argparse < / >= 3.13
    assert "--out " not in so and "--out," not in so
    code, so, se = cli("turntable", asset, "--output", tmp_path / "a", "--frames", "1", "--size", "16x16", "-q")
    assert (code, se) == (0, "") and (tmp_path / "a" / "toy" / "toy.0001.png").exists()
    code, so, se = cli("turntable", asset, "--out", tmp_path / "b", "--frames", "1", "--size", "16x16", "-q")
    assert (code, se) == (0, "") and (tmp_path / "b" / "toy" / "toy.0001.png").exists()
    code, so, se = cli("turntable", asset)
    assert (code, so) == (2, "")
    assert se == ("hierusd turntable: error: the following arguments are required: -o/--output "
                  "(see 'hierusd turntable --help')\n")


def test_a_command_loads_only_its_own_module():
    """``hierusd turntable`` imports cli/turntable.py only (start-up time); ``hierusd --help`` lists every command."""
    import subprocess
    import sys

    code = ("import io, sys\n"
            "from hierusd.cli.main import COMMANDS, main\n"
            "rc = main(['turntable', '--help'], out=io.StringIO(), err=io.StringIO())\n"
            "print(rc, sorted(m for m in sys.modules if m.startswith('hierusd.cli.')))\n"
            "out = io.StringIO()\n"
            "main(['--help'], out=out, err=io.StringIO())\n"
            "print(all(f'    {n} ' in out.getvalue() or f'    {n}\\n' in out.getvalue() for n in COMMANDS),"
            " len(COMMANDS))\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    first, second = r.stdout.splitlines()
    assert first == "0 ['hierusd.cli._args', 'hierusd.cli._console', 'hierusd.cli.main', 'hierusd.cli.turntable']"
    assert second.startswith("True ") and int(second.split()[1]) >= 13


@pytest.mark.parametrize("ratio", [0.0, float("inf")])
def test_frames_written_on_a_second_thread_are_the_same_files_in_the_same_order(tmp_path, monkeypatch, ratio):
    # OVERLAP_RATIO 0: every frame after the third is written on the writer thread while the next
    # renders; inf: never. The files, their order of report and a write error must not depend on it.
    import hierusd.turntable.render as tt
    from hierusd.raster import serial_only
    from hierusd.turntable.render import render_turntable

    if serial_only():
        pytest.skip("one rasteriser thread: frames are always written inline")
    asset = make_stage(tmp_path / "toy.usda", "Y")
    ref = render_turntable(asset, tmp_path / "ref", frames=7, size=(40, 30))
    monkeypatch.setattr(tt, "OVERLAP_RATIO", ratio)
    made = []
    real = tt.ThreadPoolExecutor
    monkeypatch.setattr(tt, "ThreadPoolExecutor", lambda *a, **k: made.append(1) or real(*a, **k))
    order = []
    plan = tt.plan_turntable(asset, tmp_path / "got", TurntableOptions(frames=7, size=(40, 30)), "toy")
    res = tt.render_frames(asset, plan, TurntableOptions(frames=7, size=(40, 30)),
                           on_frame=lambda i, status: order.append((i, status)))
    assert bool(made) == (ratio == 0.0)
    assert res["rendered"] == list(range(7)) and order == [(i, "rendered") for i in range(7)]
    for a, b in zip(ref.frames, [plan.frame_path(i) for i in range(7)]):
        assert Path(a).read_bytes() == Path(b).read_bytes()
    # a frame that cannot be written fails the call with the writer's error, after the frames before it
    (tmp_path / "bad").mkdir()
    plan = tt.plan_turntable(asset, tmp_path / "bad", TurntableOptions(frames=7, size=(40, 30)), "toy")
    plan.frame_path(5).mkdir(parents=True)  # a folder where frame 6 goes
    order.clear()
    with pytest.raises(InputError, match="toy.0006.png: is a folder"):
        tt.render_frames(asset, plan, TurntableOptions(frames=7, size=(40, 30)),
                         on_frame=lambda i, status: order.append(i))
    assert order == [0, 1, 2, 3, 4]


# ------------------------------------------------------------------------------ framing, start azimuth, background


def test_frame_one_does_not_depend_on_the_frame_count(cli, tmp_path):
    """--frames 8 and --frames 12 share frame 1 (pixel for pixel; the metadata differ: the resume key holds the
    options) and the 90-degree view (3 of 8 = 4 of 12)."""
    from hierusd import read_image

    make_stage(tmp_path / "toy.usda", "Y")
    outs = {}
    for n in (8, 12):
        code, out, err = cli("turntable", tmp_path / "toy.usda", "-o", tmp_path / f"o{n}", "--frames", str(n),
                             "--size", "40x32")
        assert code == 0, err
        outs[n] = tmp_path / f"o{n}" / "toy"
    def same(a, b):
        return np.array_equal(read_image(a), read_image(b))

    assert same(outs[8] / "toy.0001.png", outs[12] / "toy.0001.png")
    assert same(outs[8] / "toy.0003.png", outs[12] / "toy.0004.png")
    assert not same(outs[8] / "toy.0002.png", outs[12] / "toy.0002.png")
    # --start-azimuth 90 starts where the quarter turn is
    code, out, err = cli("turntable", tmp_path / "toy.usda", "-o", tmp_path / "s90", "--frames", "4",
                         "--size", "40x32", "--start-azimuth", "90")
    assert code == 0, err
    assert same(tmp_path / "s90" / "toy" / "toy.0001.png", outs[8] / "toy.0003.png")


def test_turntable_background_fit_and_padding(cli, tmp_path):
    from hierusd import read_image

    make_stage(tmp_path / "toy.usda", "Y")
    base = ("turntable", tmp_path / "toy.usda", "--frames", "2", "--size", "48x48")
    runs = {"default": (), "bg": ("--background", "1,0,0"), "sphere": ("--fit", "sphere"),
            "tight": ("--padding", "0")}
    img = {}
    for key, extra in runs.items():
        code, out, err = cli(*base, "-o", tmp_path / key, *extra)
        assert code == 0, err
        img[key] = read_image(tmp_path / key / "toy" / "toy.0001.png")
    assert np.allclose(img["bg"][0, 0, :3], [1, 0, 0], atol=1 / 255)  # a corner shows the background
    assert not np.allclose(img["default"][0, 0, :3], [1, 0, 0], atol=0.1)

    def covered(a):  # pixels that are not the corner's background colour
        return int((np.abs(a[..., :3] - a[0, 0, :3]).max(axis=2) > 1e-3).sum())

    assert covered(img["sphere"]) < covered(img["default"]) < covered(img["tight"])
    code, out, err = cli(*base, "-o", tmp_path / "x", "--padding", "-1")
    assert code == 2 and "--padding must be a number in 0..10" in err
    code, out, err = cli(*base, "-o", tmp_path / "x", "--background", "2,0,0")
    assert code == 2 and "background must be R,G,B or R,G,B,A" in err


def test_render_fit_and_padding(cli, tmp_path):
    from hierusd import read_image

    make_stage(tmp_path / "toy.usda", "Y")
    cover = {}
    for key, extra in {"box": (), "sphere": ("--fit", "sphere"), "tight": ("--padding", "0")}.items():
        out = tmp_path / f"{key}.png"
        code, so, err = cli("render", tmp_path / "toy.usda", "-o", out, "--size", "48x48",
                            "--background", "transparent", *extra)
        assert code == 0, err
        cover[key] = float((read_image(out)[..., 3] > 0).mean())
    assert cover["sphere"] < cover["box"] < cover["tight"]
