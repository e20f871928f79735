"""The codeless DOF schema: registered at import, and loadable by other USD tools through PXR_PLUGINPATH_NAME."""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from hierusd.authoring.hierarchy import build_model
from hierusd.usd.schema import schema_folder

MODELS = Path(__file__).resolve().parent.parent / "samples" / "models"

PROBE = r"""
import json, sys
from pxr import Usd
reg = Usd.SchemaRegistry()
stage = Usd.Stage.Open(sys.argv[1])
prim = stage.GetPrimAtPath("/Arm/Lower")
defn = reg.FindAppliedAPIPrimDefinition("HierusdDofAPI")
gain = prim.GetAttribute("hierusd:dof:phi:gain")
print(json.dumps({
    "hierusd_imported": "hierusd" in sys.modules,
    "known": defn is not None,
    "multiple": bool(Usd.SchemaRegistry.IsMultipleApplyAPISchema("HierusdDofAPI")),
    "has_api": bool(defn is not None and prim.HasAPI("HierusdDofAPI", "phi")),
    "gain_fallback": gain.Get() if gain else None,
    "upper": prim.GetAttribute("hierusd:dof:phi:upper").Get(),
}))
"""


def test_registered_on_import():
    from pxr import Sdf, Usd

    reg = Usd.SchemaRegistry()
    assert Usd.SchemaRegistry.IsMultipleApplyAPISchema("HierusdDofAPI")
    defn = reg.FindAppliedAPIPrimDefinition("HierusdDofAPI")
    names = set(defn.GetPropertyNames())
    assert names == {f"hierusd:dof:__INSTANCE_NAME__:{k}"
                     for k in ("op", "type", "axis", "lower", "upper", "default", "drivenBy", "gain", "offset")}
    assert reg.FindAppliedAPIPrimDefinition("HierusdNodeAPI") is not None
    stage = Usd.Stage.CreateInMemory()
    prim = stage.DefinePrim("/J", "Xform")
    assert prim.ApplyAPI("HierusdDofAPI", "knee")
    # fallbacks come from generatedSchema.usda: unbounded limits, gain 1, revolute
    assert prim.GetAttribute("hierusd:dof:knee:lower").Get() == float("-inf")
    assert prim.GetAttribute("hierusd:dof:knee:upper").Get() == float("inf")
    assert prim.GetAttribute("hierusd:dof:knee:gain").Get() == 1.0
    assert prim.GetAttribute("hierusd:dof:knee:offset").Get() == 0.0
    assert prim.GetAttribute("hierusd:dof:knee:type").Get() == "revolute"
    attr = prim.GetAttribute("hierusd:dof:knee:lower")
    assert attr.GetVariability() == Sdf.VariabilityUniform and attr.GetTypeName() == "double"
    assert (schema_folder() / "plugInfo.json").exists() and (schema_folder() / "generatedSchema.usda").exists()


def _probe(stage_path, env):
    r = subprocess.run([sys.executable, "-c", PROBE, str(stage_path)], capture_output=True, text=True, env=env,
                       timeout=120)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1])


@pytest.fixture(scope="module")
def arm_usda(tmp_path_factory):
    path = tmp_path_factory.mktemp("schema") / "arm.usda"
    build_model(MODELS / "robot_arm.json", path)
    return path


def test_other_usd_tools_load_it_through_pxr_pluginpath(arm_usda):
    env = {k: v for k, v in os.environ.items() if k != "PXR_PLUGINPATH_NAME"}
    without = _probe(arm_usda, env)
    assert without["known"] is False and without["hierusd_imported"] is False
    assert without["gain_fallback"] is None  # unknown schema: no fallback attributes
    env["PXR_PLUGINPATH_NAME"] = str(schema_folder())
    got = _probe(arm_usda, env)
    assert got == {"hierusd_imported": False, "known": True, "multiple": True, "has_api": True,
                   "gain_fallback": 1.0, "upper": 180.0}


def test_plugin_info_has_no_self_alias():
    info = json.loads((schema_folder() / "plugInfo.json").read_text())
    types = info["Plugins"][0]["Info"]["Types"]
    assert types["HierusdDofAPI"]["schemaKind"] == "multipleApplyAPI"
    assert types["HierusdNodeAPI"]["schemaKind"] == "singleApplyAPI"
    assert all("alias" not in t for t in types.values())  # FACTS: a self alias makes registration raise


def test_import_hierusd_registers_before_any_stage_and_late_use_says_how_to_fix():
    """USD reads schema plugins once: `import hierusd` registers them; after USD was used, a clear error."""
    import subprocess
    import sys

    first = ("import hierusd\nfrom pxr import Usd, UsdGeom\n"
             "s = Usd.Stage.CreateInMemory(); UsdGeom.Xform.Define(s, '/a')\n"
             "print(Usd.SchemaRegistry().FindAppliedAPIPrimDefinition('HierusdDofAPI') is not None)\n")
    import os

    clean = {k: v for k, v in os.environ.items() if k != "PXR_PLUGINPATH_NAME"}
    r = subprocess.run([sys.executable, "-c", first + "import sys\nprint('pxr.Plug' in sys.modules)\n"],
                       capture_output=True, text=True, env=clean)
    assert r.returncode == 0 and r.stdout.split() == ["True", "True"], r.stderr
    # `import hierusd` alone loads nothing of USD (render workers never do): the plugin path waits for it
    r = subprocess.run([sys.executable, "-c", "import sys, os, hierusd\nprint('pxr' in sys.modules, "
                        "os.environ['PXR_PLUGINPATH_NAME'] == str(hierusd.usd.schema.schema_folder()))"],
                       capture_output=True, text=True, env=clean)
    assert r.stdout.split() == ["False", "True"], r.stderr
    late = ("from pxr import Usd, UsdGeom\ns = Usd.Stage.CreateInMemory(); UsdGeom.Xform.Define(s, '/a')\n"
            "import hierusd\nfrom hierusd.errors import HierusdError\n"
            "try:\n    hierusd.build_model({'nodes': [{'name': 'a'}]})\n"
            "except HierusdError as e:\n    print(e)\n")
    import os

    clean = {k: v for k, v in os.environ.items() if k != "PXR_PLUGINPATH_NAME"}  # as a fresh shell has it
    r = subprocess.run([sys.executable, "-c", late], capture_output=True, text=True, env=clean)
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("USD does not know hierusd's DOF schema") and "PXR_PLUGINPATH_NAME=" in r.stdout
