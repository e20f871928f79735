"""The package layout of docs/architecture.md, checked on the source: imports only go down the folders, third-party
libraries stay behind their fences, no import cycle, no private name crosses a folder."""
import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PKG = ROOT / "hierusd"

#: The base modules (hierusd/*.py): standard library and numpy only, shared by every folder.
BASE = {"errors", "_types", "_fs", "_inputs", "_optional", "_version"}
#: folder -> the folders its modules may import (besides the base modules and its own folder).
MAY_IMPORT = {
    "geometry": set(),
    "inputs": {"geometry"},
    "images": set(),
    "raster": {"geometry", "images"},
    "usd": {"geometry"},
    "authoring": {"usd", "inputs", "geometry"},
    "inspection": {"usd", "inputs", "geometry"},
    "render": {"usd", "raster", "images", "geometry"},
    "turntable": {"render", "usd", "raster", "images", "geometry"},
    "batch": {"turntable", "render", "usd", "raster", "images", "geometry", "inputs"},
    "poser": {"render", "authoring", "usd", "raster", "images", "geometry"},
}
#: Edges across the rules above, each with its reason.
NAMED_EDGES = {
    ("hierusd/inspection/traversal.py", "authoring"): "the tree shows each DOF's value and limits "
                                                      "(authoring.articulation reads them)",
}
#: Third-party libraries and where they may be imported (folders, or files relative to hierusd/).
FENCES = {
    "pxr": {"usd", "authoring", "inspection", "render", "turntable", "batch", "poser"},
    "numba": {"raster"},
    "OpenImageIO": {"images"},
    "dask": {"batch/distributed.py"},
    "distributed": {"batch/distributed.py"},
    "trimesh": {"geometry/meshes.py"},
    "jsonschema": {"inputs"},
    "referencing": {"inputs"},
}
#: Subpackage faces that do more than carry a docstring, and why.
ACTIVE_FACES = {"raster": "sets numba's thread spin-wait and checks the kernel cache before any kernel loads"}

FILES = sorted(PKG.rglob("*.py"))


def _where(path: Path) -> str:
    """The folder of a module under hierusd/ (``""`` for the base modules and the package face)."""
    rel = path.relative_to(PKG)
    return rel.parts[0] if len(rel.parts) > 1 else ""


def _imports(path: Path):
    """(line, absolute module, [imported names]) for every import in `path`, lazy ones included;
    ``require("name")`` (hierusd._optional) counts as importing ``name``."""
    pkg = ".".join(path.relative_to(ROOT).with_suffix("").parts[:-1])
    if path.relative_to(ROOT).parts[0] == "cli":
        pkg = "hierusd.cli"
    tree = ast.parse(path.read_text(), str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield node.lineno, a.name, []
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg.split(".")
                if node.level > 1:
                    base = base[:len(base) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            yield node.lineno, mod, [a.name for a in node.names]
        elif isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "require" \
                and node.args and isinstance(node.args[0], ast.Constant):
            yield node.lineno, node.args[0].value, []


def _targets(mod: str, names: list):
    """The hierusd modules an import statement reaches: ``from hierusd.geometry import xforms`` reaches
    ``hierusd.geometry.xforms``; ``from hierusd.geometry.xforms import trs`` reaches that module."""
    out = []
    if names and (PKG.parent / mod.replace(".", "/")).is_dir():
        for n in names:
            sub = f"{mod}.{n}"
            if sub in ("hierusd.schemas", "hierusd.cli") or (PKG.parent / (sub.replace(".", "/") + ".py")).exists() \
                    or (PKG.parent / sub.replace(".", "/")).is_dir():
                out.append((sub, None))
            else:
                out.append((mod, n))
    else:
        out.extend((mod, n) for n in (names or [None]))
    return out


def _folder_of(mod: str) -> str | None:
    """``hierusd.geometry.xforms`` -> ``geometry``; base modules -> ``""``; the face -> None."""
    parts = mod.split(".")
    if len(parts) == 1:
        return None
    if (PKG / parts[1]).is_dir():
        return parts[1]
    return ""


@pytest.mark.parametrize("path", FILES, ids=lambda p: str(p.relative_to(ROOT)))
def test_imports_only_go_down(path):
    me = _where(path)
    rel = str(path.relative_to(ROOT))
    problems = []
    for line, mod, names in _imports(path):
        top = mod.split(".")[0]
        if top == "hierusd":
            for target, _name in _targets(mod, names):
                other = _folder_of(target)
                if target in ("hierusd.schemas", "hierusd._version") or target.startswith("hierusd.schemas."):
                    continue  # data; the version
                if other is None:
                    if path.name == "__init__.py" and me == "":
                        continue
                    problems.append(f"{rel}:{line}: imports the package face (hierusd); import the module instead")
                    continue
                if other == "cli":
                    problems.append(f"{rel}:{line}: imports the command line ({target})")
                    continue
                if other == me or other == "":
                    if other == "" and me == "" and target.split(".")[1] not in BASE and path.stem != "__init__":
                        problems.append(f"{rel}:{line}: a base module imports {target}")
                    continue
                if me == "":
                    if path.name == "__init__.py" and target == "hierusd.usd.schema":
                        continue  # the face registers the DOF schema on import (before any stage is opened)
                    problems.append(f"{rel}:{line}: a base module imports {target}, a folder above it")
                    continue
                if other not in MAY_IMPORT[me] and (rel, other) not in NAMED_EDGES:
                    problems.append(f"{rel}:{line}: {me}/ imports {target}; {me}/ may import only "
                                    f"{', '.join(sorted(MAY_IMPORT[me])) or 'the base modules'}")
        elif top in FENCES:
            allowed = FENCES[top]
            inside = str(path.relative_to(PKG))
            if me not in allowed and inside not in allowed:
                problems.append(f"{rel}:{line}: imports {top}, which only {', '.join(sorted(allowed))} may")
    assert not problems, "\n".join(problems)


def _module_name(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def test_no_import_cycle():
    """Module-level graph over every import, lazy ones included: a cycle hidden in a function is still a cycle."""
    graph = {}
    for path in FILES:
        me = _module_name(path)
        deps = set()
        for _line, mod, names in _imports(path):
            if not mod.startswith("hierusd"):
                continue
            for target, _ in _targets(mod, names):
                if target != me and target.startswith("hierusd.") and target.split(".")[1] != "schemas":
                    deps.add(target)
        graph[me] = deps
    # a package's face is entered when any of its modules is: treat face -> children as no edge
    state, stack, cycles = {}, [], []

    def visit(m):
        state[m] = 1
        stack.append(m)
        for d in sorted(graph.get(m, ())):
            if d not in graph:
                continue
            if state.get(d) == 1:
                cycles.append(" -> ".join(stack[stack.index(d):] + [d]))
            elif d not in state:
                visit(d)
        stack.pop()
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m)
    assert not cycles, "import cycles:\n" + "\n".join(cycles)


def _bound_modules(tree, pkg: str) -> dict:
    """Local names bound to hierusd modules by imports (``from ..geometry import xforms as X`` -> X)."""
    out = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.level:
            base = pkg.split(".")
            if node.level > 1:
                base = base[:len(base) - node.level + 1]
            mod = ".".join(base + ([node.module] if node.module else []))
            for a in node.names:
                sub = f"{mod}.{a.name}"
                if (PKG.parent / (sub.replace(".", "/") + ".py")).exists():
                    out[a.asname or a.name] = sub
    return out


@pytest.mark.parametrize("path", FILES + sorted((ROOT / "cli").glob("*.py")), ids=lambda p: str(p.relative_to(ROOT)))
def test_no_private_name_crosses_a_folder(path):
    """A ``_name`` (module or attribute) is used only inside its own folder; the base modules' are the package's
    (every folder under hierusd/ may use ``hierusd._fs``), never the command line's."""
    in_cli = path.relative_to(ROOT).parts[0] == "cli"
    me = "cli" if in_cli else _where(path)
    rel = str(path.relative_to(ROOT))
    tree = ast.parse(path.read_text())
    problems = []

    def crosses(target: str) -> bool:
        other = _folder_of(target)
        if other is None:
            return True  # the face's private names (hierusd._API...)
        if other == "":
            return in_cli
        return other != me

    for line, mod, names in _imports(path):
        if not mod.startswith("hierusd") or (in_cli and mod.startswith("hierusd.cli")):
            continue
        for target, name in _targets(mod, names):
            private_mod = any(p.startswith("_") for p in target.split(".")[1:])
            if private_mod and crosses(target):
                problems.append(f"{rel}:{line}: imports the private module {target}")
            elif name and name.startswith("_") and not name.startswith("__") and crosses(target):
                problems.append(f"{rel}:{line}: imports the private name {name} of {target}")
    pkg = ".".join(path.relative_to(ROOT).with_suffix("").parts[:-1])
    bound = _bound_modules(tree, pkg)
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id in bound \
                and node.attr.startswith("_") and not node.attr.startswith("__") and crosses(bound[node.value.id]):
            problems.append(f"{rel}:{node.lineno}: uses the private name {node.attr} of {bound[node.value.id]}")
    assert not problems, "\n".join(problems)


@pytest.mark.parametrize("face", sorted(PKG.glob("*/__init__.py")), ids=lambda p: p.parent.name)
def test_subpackage_faces_import_nothing(face):
    """A folder's __init__.py is its docstring: the public API is the package face, ``hierusd``."""
    if face.parent.name in ACTIVE_FACES:
        return
    tree = ast.parse(face.read_text())
    body = [n for n in tree.body if not (isinstance(n, ast.Expr) and isinstance(n.value, ast.Constant))]
    assert not body, f"{face.relative_to(ROOT)} holds code; the folder's modules are imported by their full names"


def test_every_module_is_in_a_known_folder():
    folders = {p.parent.name for p in FILES if p.parent != PKG}
    assert folders == set(MAY_IMPORT), f"folders without layering rules: {sorted(folders ^ set(MAY_IMPORT))}"
    base = {p.stem for p in PKG.glob("*.py")} - {"__init__"}
    assert base == BASE, f"base modules not in BASE: {sorted(base ^ BASE)}"


def test_cli_only_uses_public_hierusd():
    problems = []
    for path in sorted((ROOT / "cli").glob("*.py")):
        for line, mod, _names in _imports(path):
            top = mod.split(".")[0]
            if top in FENCES or (top == "hierusd" and mod not in ("hierusd", "hierusd.errors")
                                 and not mod.startswith("hierusd.cli")):
                problems.append(f"cli/{path.name}:{line}: imports {mod}; the CLI goes through hierusd only")
    assert not problems, "\n".join(problems)


def test_the_checks_catch_what_they_are_for(tmp_path, monkeypatch):
    """The rules above fail on an upward import, a fence breach, a private name and a cycle, naming file and line."""
    pkg = tmp_path / "hierusd"
    (pkg / "geometry").mkdir(parents=True)
    (pkg / "render").mkdir()
    for p in (pkg / "__init__.py", pkg / "geometry" / "__init__.py", pkg / "render" / "__init__.py"):
        p.write_text('"""face"""\n')
    (pkg / "geometry" / "a.py").write_text("import numpy\nfrom ..render import b\nimport pxr\n")
    (pkg / "render" / "b.py").write_text("from ..geometry.a import _hidden\nfrom ..geometry import a\n")
    monkeypatch.setattr(sys.modules[__name__], "ROOT", tmp_path)
    monkeypatch.setattr(sys.modules[__name__], "PKG", pkg)
    monkeypatch.setattr(sys.modules[__name__], "FILES", sorted(pkg.rglob("*.py")))
    with pytest.raises(AssertionError) as up:
        test_imports_only_go_down(pkg / "geometry" / "a.py")
    assert "hierusd/geometry/a.py:2: geometry/ imports hierusd.render.b" in str(up.value)
    assert "hierusd/geometry/a.py:3: imports pxr, which only" in str(up.value)
    with pytest.raises(AssertionError, match=r"hierusd/render/b.py:1: imports the private name _hidden"):
        test_no_private_name_crosses_a_folder(pkg / "render" / "b.py")
    with pytest.raises(AssertionError, match=r"hierusd.geometry.a -> hierusd.render.b -> hierusd.geometry.a"):
        test_no_import_cycle()


def test_raster_imports_without_pxr():
    code = (
        "import sys\n"
        "class Block:\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name == 'pxr' or name.startswith('pxr.'):\n"
        "            raise ImportError('pxr blocked')\n"
        "sys.meta_path.insert(0, Block())\n"
        "import hierusd.raster, hierusd.geometry.drawlist, hierusd.geometry.camera\n"
        "assert 'pxr' not in sys.modules\n"
        "print('ok')\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0 and r.stdout.strip() == "ok", r.stderr
