"""samples/ci/: the workflows pass GitHub's workflow schema, GitLab's CI schema and zizmor, and the GitHub
workflow's own command lines (read from the YAML) run against a synthetic studio-style asset repository."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

yaml = pytest.importorskip("yaml", reason="pip install -e '.[test]' (pyyaml reads the workflow)")

ROOT = Path(__file__).resolve().parent.parent
CI = ROOT / "samples" / "ci"
WORKFLOW = CI / "turntables.yml"
BIN = Path(sys.executable).parent


def _tool(name: str) -> str:
    path = shutil.which(name, path=str(BIN)) or shutil.which(name)
    assert path, f"{name} is not installed: pip install -e '.[test]'"
    return path


def _schema(path: Path) -> str:
    return "vendor.gitlab-ci" if "gitlab" in path.name else "vendor.github-workflows"


@pytest.mark.parametrize("path", sorted(CI.glob("*.yml")), ids=lambda p: p.name)
def test_workflow_passes_its_schema(path):
    """check-jsonschema's built-in schemas are vendored in the package: this runs offline."""
    r = subprocess.run([_tool("check-jsonschema"), "--builtin-schema", _schema(path), str(path)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr


@pytest.mark.parametrize("path", [p for p in sorted(CI.glob("*.yml")) if "gitlab" not in p.name], ids=lambda p: p.name)
def test_github_workflow_has_no_zizmor_finding(path):
    """zizmor --offline, pedantic: no finding at all (high ones would be e.g. actions not pinned by commit)."""
    r = subprocess.run([_tool("zizmor"), "--offline", "--persona", "pedantic", "--format", "json", str(path)],
                       capture_output=True, text=True, timeout=120)
    findings = json.loads(r.stdout or "[]")
    assert findings == [], [(f["ident"], f["determinations"]["severity"]) for f in findings]
    doc = yaml.safe_load(path.read_text())
    uses = [s["uses"] for job in doc["jobs"].values() for s in job["steps"] if "uses" in s]
    assert uses and all(len(u.split("@", 1)[1]) == 40 for u in uses)  # every action pinned by commit


def test_github_workflow_keeps_the_kernels_without_racing():
    doc = yaml.safe_load(WORKFLOW.read_text())
    job = doc["jobs"]["turntables"]
    steps = {s.get("name", s.get("uses")): s for s in job["steps"]}
    setup = [s for s in job["steps"] if s.get("uses", "").startswith("actions/setup-python@")]
    assert setup and "cache" not in setup[0].get("with", {})  # no cache: pip (an assets repo has no requirements)
    restore, save = steps["Restore the compiled kernels"], steps["Save the compiled kernels"]
    assert restore["uses"].startswith("actions/cache/restore@") and save["uses"].startswith("actions/cache/save@")
    key = restore["with"]["key"]
    assert "runner.os" in key and "python-version" in key and "steps.hierusd.outputs.version" in key
    assert save["if"].startswith("always()") and "matrix.shard == 1" in save["if"]  # one shard saves
    assert save["with"]["key"] == "${{ steps.kernels.outputs.cache-primary-key }}"
    assert "$GITHUB_STEP_SUMMARY" in steps["Write the summary"]["run"]
    assert steps["Upload the review"]["if"] == "always()"


# --------------------------------------------------------------------------------------------- the repository

def _usda(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("#usda 1.0\n" + text)


META = 'metersPerUnit = 1\n    upAxis = "Y"'


def _xform_ops(translate=None, scale=None) -> str:
    ops, lines = [], []
    if translate is not None:
        lines.append(f"double3 xformOp:translate = {translate}")
        ops.append('"xformOp:translate"')
    if scale is not None:
        lines.append(f"float3 xformOp:scale = {scale}")
        ops.append('"xformOp:scale"')
    lines.append(f"uniform token[] xformOpOrder = [{', '.join(ops)}]")
    return "\n        ".join(lines)


def build_repository(repo: Path) -> None:
    """The way studios lay assets out: an asset of sublayered geometry and material layers with a variant set whose
    variants reference layers of their own, a second asset, a shot referencing both, a camera-only layer, two
    model.usda in different folders, and a layer with nothing to draw."""
    _usda(repo / "assets/chair/chair.usda", f'''(
    defaultPrim = "chair"
    {META}
    subLayers = [@./chair_mat.usda@, @./chair_geo.usda@]
)
def Xform "chair" (
    kind = "component"
    variants = {{
        string color = "red"
    }}
    prepend variantSets = "color"
)
{{
    variantSet "color" = {{
        "red" {{
            over "Seat" (
                prepend references = @./variants/chair_red.usda@
            )
            {{
            }}
        }}
        "blue" {{
            over "Seat" (
                prepend references = @./variants/chair_blue.usda@
            )
            {{
            }}
        }}
    }}
}}
''')
    _usda(repo / "assets/chair/chair_geo.usda", f'''(
    defaultPrim = "chair"
    {META}
)
def Xform "chair"
{{
    def Cube "Seat"
    {{
        double size = 1
        {_xform_ops(scale=(1.2, 0.2, 1.2))}
    }}
    def Cube "Back"
    {{
        double size = 1
        {_xform_ops(translate=(0, 0.7, -0.55), scale=(1.2, 1.2, 0.12))}
    }}
}}
''')
    _usda(repo / "assets/chair/chair_mat.usda", f'''(
    defaultPrim = "chair"
    {META}
)
over "chair"
{{
    def Scope "Looks"
    {{
        def Material "Wood"
        {{
        }}
    }}
}}
''')
    for name, rgb in (("red", "0.8, 0.15, 0.1"), ("blue", "0.1, 0.2, 0.85")):
        _usda(repo / f"assets/chair/variants/chair_{name}.usda", f'''(
    defaultPrim = "Seat"
    {META}
)
def Cube "Seat"
{{
    color3f[] primvars:displayColor = [({rgb})]
}}
''')
    _usda(repo / "assets/lamp/lamp.usda", f'''(
    defaultPrim = "lamp"
    {META}
)
def Xform "lamp" (
    kind = "component"
)
{{
    def Cylinder "Pole"
    {{
        double radius = 0.08
        double height = 2
        uniform token axis = "Y"
        color3f[] primvars:displayColor = [(0.7, 0.7, 0.7)]
    }}
    def Sphere "Bulb"
    {{
        double radius = 0.3
        color3f[] primvars:displayColor = [(1, 0.9, 0.3)]
        {_xform_ops(translate=(0, 1.1, 0))}
    }}
}}
''')
    for folder, shape, rgb in (("a", "Cone", "0.2, 0.7, 0.3"), ("b", "Sphere", "0.7, 0.3, 0.6")):
        _usda(repo / f"assets/props/{folder}/model.usda", f'''(
    defaultPrim = "model"
    {META}
)
def Xform "model" (
    kind = "component"
)
{{
    def {shape} "Body"
    {{
        color3f[] primvars:displayColor = [({rgb})]
    }}
    def Cube "Base"
    {{
        double size = 0.4
        {_xform_ops(translate=(0.8, -0.8, 0.3))}
    }}
}}
''')
    _usda(repo / "assets/shots/s010.usda", f'''(
    defaultPrim = "s010"
    {META}
)
def Xform "s010" (
    kind = "assembly"
)
{{
    def Xform "chair1" (
        prepend references = @../chair/chair.usda@
    )
    {{
        {_xform_ops(translate=(-1.5, 0, 0))}
    }}
    def Xform "lamp1" (
        prepend references = @../lamp/lamp.usda@
    )
    {{
        {_xform_ops(translate=(1.5, 0, 0))}
    }}
}}
''')
    _usda(repo / "assets/cameras/shotcam.usda", f'''(
    defaultPrim = "shotcam"
    {META}
)
def Camera "shotcam"
{{
    {_xform_ops(translate=(0, 1, 8))}
}}
''')
    _usda(repo / "assets/notes/empty.usda", f'''(
    {META}
)
def Scope "Notes"
{{
}}
''')


def _steps(job: str) -> dict:
    doc = yaml.safe_load(WORKFLOW.read_text())
    return {s.get("name", s.get("uses")): s for s in doc["jobs"][job]["steps"]}


def _run_step(step: dict, repo: Path, **env) -> subprocess.CompletedProcess:
    """A workflow step's own `run:` script, in bash, with the workflow's env block and the step's (matrix values
    given here), hierusd from this test's environment, and smaller FRAMES/SIZE so the test stays short."""
    doc = yaml.safe_load(WORKFLOW.read_text())
    base = {k: str(v) for k, v in doc["env"].items() if "${{" not in str(v)}  # NUMBA_CACHE_DIR: the runner's
    step_env = {k: str(v) for k, v in (step.get("env") or {}).items()}
    full = dict(os.environ)
    for layer in (base, step_env, {"FRAMES": "4", "SIZE": "48x48", "CI": "true"}, env):
        full.update(layer)
    full["PATH"] = f"{BIN}{os.pathsep}{full.get('PATH', '')}"
    assert "${{" not in " ".join(full[k] for k in step_env)  # every expression was given a value here
    return subprocess.run(["bash", "-e", "-c", step["run"]], cwd=repo, env=full, capture_output=True, text=True,
                          timeout=300)


def _shards() -> list:
    return yaml.safe_load(WORKFLOW.read_text())["jobs"]["turntables"]["strategy"]["matrix"]["shard"]


def _check_all_shards(repo: Path) -> dict:
    """Every shard's run of the workflow, each in a clean out/ (each is a machine of its own in CI)."""
    render = _steps("turntables")["Render turntables and compare with the goldens"]
    results = {}
    for shard in _shards():
        shutil.rmtree(repo / "out", ignore_errors=True)
        p = _run_step(render, repo, SHARD=str(shard))
        summary = json.loads((repo / "out/summary.json").read_text())
        junit = ET.parse(repo / "out/junit.xml").getroot()
        saved = repo / f"out-{shard}"
        shutil.rmtree(saved, ignore_errors=True)
        shutil.copytree(repo / "out", saved)
        results[shard] = (p.returncode, summary, junit, p.stderr, saved)
    return results


RENDERED = {"a/model", "b/model", "chair", "lamp", "s010"}
NOTHING_TO_DRAW = {"shotcam", "empty"}
PARTS = {"assets/chair/chair_geo.usda", "assets/chair/chair_mat.usda", "assets/chair/variants/chair_red.usda",
         "assets/chair/variants/chair_blue.usda"}


def test_the_workflow_on_a_studio_repository(tmp_path):
    repo = tmp_path / "repo"
    build_repository(repo)

    # approve: the update-goldens job, then "commit" new-goldens/ as goldens/
    p = _run_step(_steps("update-goldens")["Render new goldens"], repo)
    assert p.returncode == 0, p.stderr
    approved = sorted(str(d.relative_to(repo / "new-goldens").as_posix())
                      for d in (repo / "new-goldens").rglob("*") if any(d.glob("*.golden.json")))
    assert approved == sorted(RENDERED)
    assert (repo / "out/report/index.html").is_file()
    (repo / "new-goldens").rename(repo / "goldens")
    shutil.rmtree(repo / "out")

    # every shard against the approved goldens: all pass; together they render each asset once
    results = _check_all_shards(repo)
    seen = {}
    for shard, (code, summary, junit, err, _) in results.items():
        assert code == 0, err
        for a in summary["assets"]:
            assert a["name"] not in seen, f"{a['name']} rendered by two shards"
            seen[a["name"]] = a["status"]
        assert {x["stage"] for x in summary["skipped_layers"]} == PARTS
        assert all(x["reason"].startswith("part of another asset: ") for x in summary["skipped_layers"])
        assert summary["stale_goldens"] == []
    assert {n for n, s in seen.items() if s == "ok"} == RENDERED
    assert {n for n, s in seen.items() if s == "skipped"} == NOTHING_TO_DRAW

    # change one asset (b/model's colour): its shard fails on its frames, nothing else fails
    path = repo / "assets/props/b/model.usda"
    path.write_text(path.read_text().replace("0.7, 0.3, 0.6", "0.2, 0.3, 0.9"))
    results = _check_all_shards(repo)
    failing = {}
    for shard, (code, summary, junit, err, saved) in results.items():
        names = {a["name"]: a for a in summary["assets"]}
        others = {n: a["status"] for n, a in names.items() if n != "b/model"}
        assert set(others.values()) <= {"ok", "skipped"}, others
        if "b/model" not in names:
            assert code == 0, err
            assert junit.get("failures") == "0" and junit.get("errors") == "0"
            continue
        assert code == 1
        b = names["b/model"]
        assert b["status"] == "golden-failed"
        bad = [c for c in b["golden"] if c["status"] == "fail"]
        assert bad and all(c["status"] == "fail" for c in b["golden"])  # the colour shows in every view
        failing = {"shard": shard, "checks": bad, "saved": saved, "junit": junit, "err": err}
    assert failing, "no shard rendered b/model"

    # the triplet of every failing frame, beside the frame and in the report
    saved = failing["saved"]
    for c in failing["checks"]:
        triplet = saved / Path(c["triplet"]).relative_to("out")  # the workflow's paths are relative to the repo
        assert triplet.is_file() and triplet.name.endswith(".triplet.png")
        assert f"{c['path']}: " in failing["err"] and f"golden | new | difference: {c['triplet']}" in failing["err"]
    index = (saved / "report/index.html").read_text()
    assert "http://" not in index and "https://" not in index  # no network: the pictures are beside it
    for c in failing["checks"]:
        rel = f"assets/b/model/{Path(c['triplet']).name}"
        assert f"src='{rel}'" in index and (saved / "report" / rel).is_file()
    assert index.index("id='b/model'") < min(index.index(f"id='{n}'") for n in
                                            {a["name"] for a in json.loads((saved / "summary.json").read_text())
                                             ["assets"]} - {"b/model"})  # failing first
    assert "--fail <code>" not in index and "<code>--fail 0.02</code>" in index  # the thresholds
    shard = failing["shard"]
    assert (f"<code>hierusd turntable &#x27;assets/**/*.usd*&#x27; -o out/turntables --frames 4 --size 48x48 "
            f"--golden goldens --jobs 2 --timeout 600 --shard {shard}/3 ") in index  # the command line, as run

    # the JUnit file: failures exactly for b/model's frames; the nothing-to-draw layers skipped, not failed
    cases = failing["junit"].iter("testcase")
    failed = sorted(c.get("name") for c in cases if c.find("failure") is not None)
    assert failed == sorted(f"golden frame {c['frame']}" for c in failing["checks"])
    assert all(c.get("classname") == "hierusd.turntable.b/model"
               for c in failing["junit"].iter("testcase") if c.find("failure") is not None)

    # the summary step writes the report's summary into the job summary
    summary_file = tmp_path / "step-summary.md"
    shutil.rmtree(repo / "out", ignore_errors=True)
    shutil.copytree(saved, repo / "out")
    p = _run_step(_steps("turntables")["Write the summary"], repo, GITHUB_STEP_SUMMARY=str(summary_file))
    assert p.returncode == 0, p.stderr
    text = summary_file.read_text()
    assert "| b/model | golden-failed |" in text and text == (saved / "report/summary.md").read_text()

    # a removed asset's goldens are flagged as stale (by shard 1), not failed
    shutil.rmtree(repo / "assets/lamp")
    (repo / "assets/shots/s010.usda").unlink()
    path.write_text(path.read_text().replace("0.2, 0.3, 0.9", "0.7, 0.3, 0.6"))
    results = _check_all_shards(repo)
    assert all(code == 0 for code, *_ in results.values()), [r[3] for r in results.values()]
    assert results[1][1]["stale_goldens"] == ["lamp", "s010"]
    assert "stale golden: no asset of this run is named lamp" in results[1][3]
    assert all(r[1]["stale_goldens"] == [] for k, r in results.items() if k != 1)
