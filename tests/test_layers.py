"""The layering of STYLE.md: a lower layer never imports a higher one."""
import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PKG = ROOT / "hierusd"

LAYERS = {
    0: {"errors", "_optional", "_types", "_fs", "_inputs", "__init__", "_teapot", "_webp"},
    1: {"xforms", "tables", "arrays", "primitives", "camera", "drawlist", "tessellate", "model", "meshes",
        "tablevalues", "jsondocs", "modelfile"},
    2: {"raster", "imageio", "srgb"},
    3: {"usdmath", "schema", "stageio", "symbols", "clones", "convert", "hierarchy", "articulation",
        "traversal", "extract", "inspection", "xformops", "stagetools", "explain", "stagequery", "samples_build", "overlay",
        "extractor"},
    4: {"render", "turntable", "batch", "poser", "poser_http", "distributed", "golden", "workers",
        "_forkserver_preload", "turntableplan", "batchinputs", "batchreport"},
}
LAYER_OF = {m: k for k, mods in LAYERS.items() for m in mods}
THIRD_PARTY = {"pxr": 3, "numba": 2, "OpenImageIO": 2, "trimesh": 1}
# value modules any same-layer module may use
SHARED_SAME_LAYER = {"drawlist", "camera", "xforms"}
# same-layer imports with a reason (STYLE.md: "independent unless there is a reason")
SAME_LAYER_REASONS = {
    ("tablevalues", "arrays"),  # a JSON table carries array definitions, expanded by ArrayDef.parts
    ("tables", "tablevalues"),  # tables are read into these values
    ("tables", "jsondocs"),  # JSON tables are schema-checked; their errors get their JSON line
    ("modelfile", "jsondocs"),  # a model file's errors get their JSON line the way tables' do (json_lines)
    ("modelfile", "model"),  # model files are read into these values
    ("primitives", "meshes"),  # the builders weld their polygon soup into a MeshData
    ("turntableplan", "golden"),  # the options carry the golden thresholds
    ("turntableplan", "render"),  # the options' time "auto" is render's AUTO_TIME
    ("batchinputs", "turntableplan"),  # globs skip the turntable camera layers (CAMERA_SUFFIX)
    ("imageio", "srgb"),  # 8-bit files store sRGB-encoded values
    ("raster", "srgb"),  # the rasteriser lends srgb its compiled 8-bit encoding loop (numba lives in raster)
}
# modules allowed to import these (besides their layer rule)
ONLY_IN = {"numba": {"raster"}, "OpenImageIO": {"imageio"}}


def _module_name(path: Path) -> str:
    rel = path.relative_to(PKG)
    return rel.parts[0] if len(rel.parts) > 1 else rel.stem


def _imports(path: Path):
    tree = ast.parse(path.read_text(), str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield a.name
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative
                base = "hierusd"
                if path.parent != PKG and node.level == 2:
                    base = "hierusd"
                elif path.parent != PKG and node.level == 1:
                    base = f"hierusd.{path.parent.name}"
                mod = f"{base}.{node.module}" if node.module else base
                if node.module is None:
                    for a in node.names:
                        yield f"{base}.{a.name}"
                    continue
                yield mod
            else:
                yield node.module or ""


FILES = sorted(p for p in PKG.rglob("*.py"))


@pytest.mark.parametrize("path", FILES, ids=lambda p: str(p.relative_to(ROOT)))
def test_layering(path):
    me = _module_name(path)
    assert me in LAYER_OF, f"{me} is not in the layer map of tests/test_layers.py (STYLE.md)"
    mine = LAYER_OF[me]
    for name in _imports(path):
        top = name.split(".")[0]
        if top == "hierusd":
            parts = name.split(".")
            if len(parts) == 1:
                continue
            other = parts[1]
            if other == "schemas":  # data package
                continue
            if other == me:
                continue
            if me == "__init__" and other == "schema":
                continue  # issue 5: the DOF schema registers on `import hierusd` (see _register_usd_schemas)
            assert other in LAYER_OF, f"{path.name} imports unknown module hierusd.{other}"
            assert LAYER_OF[other] <= mine, f"{path.name} (L{mine}) imports hierusd.{other} (L{LAYER_OF[other]})"
            if LAYER_OF[other] == mine and mine in (1, 2):
                assert other in SHARED_SAME_LAYER or (me, other) in SAME_LAYER_REASONS, \
                    f"{path.name} imports same-layer hierusd.{other}"
        elif top in THIRD_PARTY:
            assert mine >= THIRD_PARTY[top], f"{path.name} (L{mine}) imports {top}"
            if top in ONLY_IN:
                assert me in ONLY_IN[top], f"{path.name} imports {top}, which only {ONLY_IN[top]} may"


def test_cli_only_uses_public_hierusd():
    for path in sorted((ROOT / "cli").glob("*.py")):
        for name in _imports(path):
            if name.startswith("pxr") or name.split(".")[0] in ("numba", "OpenImageIO", "trimesh"):
                pytest.fail(f"cli/{path.name} imports {name}; the CLI goes through hierusd only")


def test_raster_imports_without_pxr():
    code = (
        "import sys\n"
        "class Block:\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name == 'pxr' or name.startswith('pxr.'):\n"
        "            raise ImportError('pxr blocked')\n"
        "sys.meta_path.insert(0, Block())\n"
        "import hierusd.raster, hierusd.drawlist, hierusd.camera\n"
        "assert 'pxr' not in sys.modules\n"
        "print('ok')\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0 and r.stdout.strip() == "ok", r.stderr
