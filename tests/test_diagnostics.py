"""USD's own diagnostics: captured by a Tf diagnostic delegate, said once each as one hierusd line naming the
layer and prim, in every command; nothing of USD's multi-line C++ text reaches stderr."""
from __future__ import annotations

import subprocess
import sys

import pytest

from hierusd.usd.diagnostics import UsdDiagnostic, parse

MISSING_REF = """#usda 1.0
(
    defaultPrim = "World"
    metersPerUnit = 1
    upAxis = "Y"
)
def Xform "World"
{
    def Xform "Ref" (
        references = @missing.usda@
    )
    {
    }
    def Cube "Box"
    {
    }
}
"""


def _hierusd(*args, cwd):
    code = "from hierusd.cli.main import entry; entry()"
    return subprocess.run([sys.executable, "-c", code, *map(str, args)], capture_output=True, text=True,
                          timeout=120, cwd=cwd)


@pytest.mark.parametrize("command", [["xforms"], ["tree"], ["check", "--skip", "CompositionErrorTest,MissingReferenceValidator"],
                                     ["flatten", "-o", "flat.usda"]])
def test_a_missing_reference_is_one_line_naming_layer_and_prim(tmp_path, command):
    (tmp_path / "shot.usda").write_text(MISSING_REF)
    p = _hierusd(command[0], "shot.usda", *command[1:], cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    lines = p.stderr.splitlines()
    want = (f"hierusd {command[0]}: warning: shot.usda:</World/Ref>: Could not open asset @missing.usda@ "
            f"for reference (USD warning)")
    assert want in lines
    assert "Warning: in " not in p.stderr and ".cpp" not in p.stderr and "0x" not in p.stderr
    # nothing but hierusd's own lines (flatten's "wrote ..." is its progress message)
    assert all(ln.startswith((f"hierusd {command[0]}: ", "wrote flat.usda")) for ln in lines)
    assert len(lines) == len(set(lines))  # each said once


def test_render_says_a_composition_error_once(tmp_path):
    """render reports the missing reference itself (naming the prim, 'drawn without it'); USD's copy is not added."""
    (tmp_path / "shot.usda").write_text(MISSING_REF)
    p = _hierusd("render", "shot.usda", "-o", "shot.png", "--size", "32x32", cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    warnings = [ln for ln in p.stderr.splitlines() if ": warning: " in ln]
    assert warnings == ["hierusd render: warning: shot.usda:</World/Ref>: could not open asset @missing.usda@ "
                        "for reference; drawn without it"]


def test_a_repeated_usd_warning_is_said_once(tmp_path):
    """An xformOp USD cannot read is a warning every time a transform is computed; hierusd says it once."""
    (tmp_path / "ops.usda").write_text(
        '#usda 1.0\n(\n    metersPerUnit = 1\n    upAxis = "Y"\n)\ndef Xform "W" {\n'
        '    float3 xformOp:translate = (1, 2, 3)\n'
        '    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateX"]\n}\n')
    code = ("from pxr import UsdGeom\nimport hierusd\nfrom hierusd.usd import diagnostics\n"
            "s = hierusd.open_stage('ops.usda')\n"
            "for _ in range(3): UsdGeom.Xformable(s.GetPrimAtPath('/W')).GetLocalTransformation()\n"
            "for line in hierusd.take_usd_diagnostics(): print(line)\n"
            "UsdGeom.Xformable(s.GetPrimAtPath('/W')).GetLocalTransformation()\n"
            "print(len(hierusd.take_usd_diagnostics()))\n")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert p.returncode == 0 and p.stderr == "", p.stderr
    assert p.stdout.splitlines() == [
        "ops.usda:</W>: Unable to get attribute associated with the xformOp 'xformOp:rotateX', on the prim at path "
        "</W>. Skipping xformOp in the computation of the local transformation at prim (USD warning)", "0"]


@pytest.mark.parametrize("text, code, want", [
    ("In </World/Ref>: Could not open asset @missing.usda@ for reference introduced by @/abs/a.usda@</World/Ref>. "
     "(instantiating stage on stage @/abs/a.usda@ <0x55a37daef120>)", "TF_DIAGNOSTIC_WARNING_TYPE",
     UsdDiagnostic("warning", "/abs/a.usda", "/World/Ref", "Could not open asset @missing.usda@ for reference")),
    ("Failed to resolve reference @m.usda@ with computed asset path @m.usda@ found in layer @x.usda@.",
     "TF_DIAGNOSTIC_WARNING_TYPE",
     UsdDiagnostic("warning", "x.usda", None, "Failed to resolve reference @m.usda@ with computed asset path @m.usda@")),
    ("something\n   on two lines", "TF_DIAGNOSTIC_STATUS_TYPE", UsdDiagnostic("status", "ctx.usda", None,
                                                                          "something on two lines")),
    ("bad thing at </A/B>", "TF_DIAGNOSTIC_RUNTIME_ERROR_TYPE", UsdDiagnostic("error", "ctx.usda", "/A/B",
                                                                            "bad thing at </A/B>")),
])
def test_parse(text, code, want):
    assert parse(text, code, context="ctx.usda") == want


def test_text_form():
    assert str(UsdDiagnostic("warning", "a.usda", "/W", "msg")) == "a.usda:</W>: msg (USD warning)"
    assert str(UsdDiagnostic("error", None, "/W", "msg")) == "</W>: msg (USD error)"
    assert str(UsdDiagnostic("status", None, None, "msg")) == "msg (USD status)"
