"""UsdLux lights to rows and domes, each number against its formula; the lighting modes."""
import math

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux

from hierusd.geometry import looks
from hierusd.raster.lighting import Lighting, resolve_mode
from hierusd.render.extract import extract_scene
from hierusd.render.lights import scene_lights


def _stage(text: str):
    stage = Usd.Stage.CreateInMemory()
    stage.GetRootLayer().ImportFromString("#usda 1.0\n" + text)
    return stage


def _lights(stage):
    warn = []
    got = scene_lights(stage, Usd.TimeCode.Default(), lambda p, m: warn.append(f"{p}: {m}"))
    return got, warn


def test_colour_is_intensity_exposure_colour_temperature_and_area():
    s = Usd.Stage.CreateInMemory()
    sp = UsdLux.SphereLight.Define(s, "/S")
    sp.CreateIntensityAttr(3.0)
    sp.CreateExposureAttr(2.0)
    sp.CreateColorAttr((0.5, 1.0, 0.25))
    sp.CreateRadiusAttr(0.2)
    sp.CreateEnableColorTemperatureAttr(True)
    sp.CreateColorTemperatureAttr(3000.0)
    sp.AddTranslateOp().Set((1, 2, 3))
    rect = UsdLux.RectLight.Define(s, "/R")
    rect.CreateWidthAttr(2.0)
    rect.CreateHeightAttr(0.5)
    rect.CreateNormalizeAttr(True)
    rect.CreateIntensityAttr(7.0)
    d = UsdLux.DistantLight.Define(s, "/D")
    d.AddRotateXOp().Set(-90.0)  # shines along its -Z: now straight down -Y
    got, warn = _lights(s)
    assert warn == []
    rows = dict(zip(got.names, got.lights))
    bb = np.asarray(UsdLux.BlackbodyTemperatureAsRgb(3000.0), np.float64)
    want = np.array([0.5, 1.0, 0.25]) * 3.0 * 4.0 * bb * math.pi * 0.2 ** 2
    np.testing.assert_allclose(rows["/S"][looks.C_LCOLOR:looks.C_LCOLOR + 3], want, rtol=1e-6)
    np.testing.assert_allclose(rows["/S"][looks.C_LPOS:looks.C_LPOS + 3], (1, 2, 3))
    assert rows["/S"][looks.C_LKIND] == looks.L_SPHERE and rows["/S"][looks.C_LFALLOFF] == 2
    np.testing.assert_allclose(rows["/R"][looks.C_LCOLOR:looks.C_LCOLOR + 3], 7.0)  # normalize: no area factor
    ang = math.radians(0.53)
    np.testing.assert_allclose(rows["/D"][looks.C_LCOLOR:looks.C_LCOLOR + 3],
                               50000.0 * 2 * math.pi * (1 - math.cos(ang / 2)), rtol=1e-5)
    np.testing.assert_allclose(rows["/D"][looks.C_LDIR:looks.C_LDIR + 3], (0, -1, 0), atol=1e-9)


def test_pre_inputs_attribute_names_are_read():
    s = _stage('def SphereLight "Old" {\n float intensity = 5\n color3f color = (1, 0.5, 0)\n float radius = 1\n'
               ' bool normalize = 1\n}\n')
    got, _ = _lights(s)
    np.testing.assert_allclose(got.lights[0, looks.C_LCOLOR:looks.C_LCOLOR + 3], (5, 2.5, 0))


def test_invisible_lights_are_left_out_and_unsupported_ones_warn():
    s = _stage('def SphereLight "Off" {\n token visibility = "invisible"\n}\ndef CylinderLight "C" {\n}\n'
               'def SphereLight "Linked" {\n rel collection:lightLink:includes = </Off>\n'
               ' bool collection:lightLink:includeRoot = 0\n}\n')
    got, warn = _lights(s)
    assert got.names == ("/Linked",)
    assert warn == ["/C: not drawn: CylinderLight is not supported by the rasteriser",
                    "/Linked: light linking is ignored: the light shines on every prim"]


def test_a_constant_dome_and_a_two_tone_dome_give_their_exact_irradiance(tmp_path):
    """Irradiance / pi at normal n: a constant dome L gives L; a dome of L1 above the horizon and L0 below gives
    L0 + (L1 - L0)(1 + n.up)/2 (the cosine lobe's exact integral)."""
    import OpenImageIO as oiio

    img = np.zeros((32, 64, 3), np.float32)
    img[:16] = (2.0, 1.0, 0.5)  # top half (+Y)
    img[16:] = (0.1, 0.2, 0.3)
    out = oiio.ImageOutput.create(str(tmp_path / "sky.exr"))
    out.open(str(tmp_path / "sky.exr"), oiio.ImageSpec(64, 32, 3, "float"))
    out.write_image(img)
    out.close()
    s = Usd.Stage.CreateNew(str(tmp_path / "a.usda"))
    dome = UsdLux.DomeLight.Define(s, "/Dome")
    dome.CreateTextureFileAttr("./sky.exr")
    dome.CreateIntensityAttr(0.5)
    got, warn = _lights(s)
    assert warn == [] and got.dome is not None
    basis = looks._sh_basis
    for n in ((0, 1, 0), (1, 0, 0), (0, -1, 0), (0.6, 0.0, 0.8), (0, 0.6, -0.8)):
        x, y, z = (np.array(float(v)) for v in n)
        e = basis(x, y, z) @ got.dome.sh
        want = 0.5 * (np.array([0.1, 0.2, 0.3]) + (np.array([2.0, 1.0, 0.5]) - (0.1, 0.2, 0.3)) * (1 + n[1]) / 2)
        np.testing.assert_allclose(e, want, atol=2e-3)
    const = looks.Environment.constant((0.3, 0.6, 0.9))
    np.testing.assert_allclose(basis(np.array(0.3), np.array(-0.4), np.array(0.866)) @ const.sh, (0.3, 0.6, 0.9),
                               atol=1e-6)


def test_dome_pole_axis_z_turns_the_dome_onto_a_z_up_stage():
    s = _stage('(\n upAxis = "Z"\n)\ndef DomeLight_1 "D" {\n token poleAxis = "scene"\n}\n')
    got, _ = _lights(s)
    # world +Z is the dome's +Y (its top pole)
    np.testing.assert_allclose(got.dome.to_dome @ np.array([0.0, 0.0, 1.0]), (0, 1, 0), atol=1e-12)


def test_auto_is_the_stage_lights_when_there_are_any_else_the_camera_light():
    lit = _stage('def Cube "C" {\n}\ndef DistantLight "L" {\n}\n')
    dark = _stage('def Cube "C" {\n}\n')
    assert resolve_mode("auto", extract_scene(lit)) == "stage"
    assert resolve_mode("auto", extract_scene(dark)) == "camera"
    assert resolve_mode("studio", extract_scene(lit)) == "studio"
    with pytest.raises(ValueError):
        resolve_mode("sun", extract_scene(dark))


def test_camera_light_is_a_point_at_the_eye_with_usdviews_ambient():
    m = np.eye(4)
    m[:3, 3] = (4, 5, 6)
    fl = Lighting("camera").frame(m)
    (row,) = fl.lights
    assert row[looks.C_LKIND] == looks.L_SPHERE and row[looks.C_LFALLOFF] == 0
    np.testing.assert_allclose(row[looks.C_LPOS:looks.C_LPOS + 3], (4, 5, 6))
    assert fl.ambient == pytest.approx(2 * 0.01 * 0.2)  # the scene's and the light's ambient, x material 0.2
    assert (fl.mat_specular, fl.shininess) == (0.1, 32.0)
