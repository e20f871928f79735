"""Asset discovery (hierusd.batch.discover): which matched layers are assets, their names, manifests with options."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from hierusd import InputError
from hierusd.batch.discover import find_assets, qualified_names

from _stages import make_stage


def _layer(path: Path, body: str, default: str | None = None, kind: str | None = None, sublayers=()) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    meta = [f'defaultPrim = "{default}"'] if default else []
    if sublayers:
        meta.append("subLayers = [" + ", ".join(f"@{s}@" for s in sublayers) + "]")
    head = "(\n    " + "\n    ".join(meta) + "\n)\n" if meta else ""
    kind_txt = f' (\n    kind = "{kind}"\n)' if kind else ""
    path.write_text(f"#usda 1.0\n{head}" + body.replace("KIND", kind_txt))
    return path


def test_qualified_names_only_where_stems_collide(tmp_path):
    stages = [str(tmp_path / p) for p in ("x/a/model.usda", "y/a/model.usda", "b/model.usda", "chair.usda",
                                          "c/chair2.usdc")]
    names = qualified_names(stages)
    # one folder tells b/ from the a/ ones; the two a/ need one more
    assert [names[s] for s in stages] == ["x/a/model", "y/a/model", "b/model", "chair", "chair2"]
    two = qualified_names([str(tmp_path / "a/model.usda"), str(tmp_path / "b/model.usda")])
    assert sorted(two.values()) == ["a/model", "b/model"]


def test_parts_are_left_out_and_models_that_are_used_stay(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    _layer(tmp_path / "set/geo.usda", 'def Xform "chair" {\n    def Cube "C" {\n    }\n}\n', "chair")
    _layer(tmp_path / "set/heavy.usda", 'def Xform "lamp" {\n    def Sphere "S" {\n    }\n}\n', "lamp")
    _layer(tmp_path / "set/chair.usda", 'def Xform "chair"KIND\n{\n}\n', "chair", "component",
           sublayers=["./geo.usda"])
    _layer(tmp_path / "set/lamp.usda", 'def Xform "lamp" (\n    kind = "component"\n    payload = @./heavy.usda@\n)\n'
           '{\n}\n', "lamp")
    _layer(tmp_path / "set/shot.usda", 'def Xform "shot" {\n    def "c" (\n        references = @./chair.usda@\n'
           '    )\n    {\n    }\n    def "g" (\n        references = @./geo.usda@\n    )\n    {\n    }\n}\n', "shot")
    sel = find_assets(["set/*.usda"])
    assert [a.name for a in sel.assets] == ["chair", "lamp", "shot"]
    assert dict(sel.skipped) == {
        "set/geo.usda": "part of another asset: sublayered by set/chair.usda",
        "set/heavy.usda": "part of another asset: a payload of set/lamp.usda"}
    # a path you name is rendered as named, part or not; --every-layer keeps every match
    assert [a.name for a in find_assets(["set/geo.usda"]).assets] == ["geo"]
    assert [a.name for a in find_assets(["set/*.usda", "set/geo.usda"]).assets] == ["chair", "geo", "lamp", "shot"]
    assert len(find_assets(["set/*.usda"], discover_globs=False).assets) == 5


def test_a_layer_that_cannot_be_read_is_kept_to_fail_with_its_reason(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    make_stage(tmp_path / "ok.usda")
    (tmp_path / "bad.usda").write_text("#usda 1.0\ndef Xform \"W\" {\n")
    assert [a.name for a in find_assets(["*.usda"]).assets] == ["bad", "ok"]


@pytest.mark.parametrize("suffix", [".toml", ".json"])
def test_manifest_names_assets_and_gives_them_options(cli, tmp_path, suffix):
    make_stage(tmp_path / "one" / "model.usda")
    make_stage(tmp_path / "two" / "model.usda", "Z")
    if suffix == ".toml":
        text = ('[[assets]]\nstage = "one/model.usda"\nname = "hero"\noptions = { frames = 2, elevation = 40, '
                'fail = 0.05 }\n\n[[assets]]\nstage = "two/*.usda"\n')
    else:
        text = json.dumps({"assets": [{"stage": "one/model.usda", "name": "hero",
                                       "options": {"frames": 2, "elevation": 40, "fail": 0.05}},
                                      "two/*.usda"]})
    man = tmp_path / f"assets{suffix}"
    man.write_text(text)
    code, out, err = cli("turntable", "--manifest", man, "-o", tmp_path / "out", "--frames", "3",
                         "--size", "32x32", "--json")
    assert code == 0, err
    doc = json.loads(out)
    got = {a["name"]: (a["frames"], a["options"]) for a in doc["assets"]}
    assert got == {"hero": (2, {"frames": 2, "elevation": 40, "fail": 0.05}), "model": (3, {})}
    rec = json.loads((tmp_path / "out/hero/hero.turntable.json").read_text())  # named: files take its name
    assert rec["options"]["elevation"] == 40 and len(rec["frames"]) == 2


@pytest.mark.parametrize("text, where, message", [
    ('[[assets]]\nstage = "a.usda"\noptions = { zoom = 2 }\n', "assets[0]: options: zoom", "unknown option"),
    ('[[assets]]\nstage = "*.usda"\nname = "x"\n', "assets[0]: name", "a glob's matches cannot share one name"),
    ('[[assets]]\nname = "x"\n', "assets[0]", "each asset needs 'stage', a path or glob"),
    ('[[assets]]\nstage = "a.usda"\nname = "../x"\n', "assets[0]: name", "asset name '../x' must be letters"),
    ('[[assets]]\nstage = "a.usda"\ncolour = 1\n', "assets[0]: colour", "unknown field"),
    ("assets = 3\n", None, "a manifest holds a list 'assets'"),
    ("[[assets]\n", None, "not a TOML manifest: "),
])
def test_manifest_mistakes_name_the_entry(tmp_path, text, where, message):
    make_stage(tmp_path / "a.usda")
    man = tmp_path / "m.toml"
    man.write_text(text)
    with pytest.raises(InputError) as e:
        find_assets([], [man])
    assert e.value.source == str(man) and e.value.where == where and e.value.message.startswith(message)


def test_bad_option_values_and_name_collisions_are_one_line(cli, tmp_path):
    make_stage(tmp_path / "a.usda")
    make_stage(tmp_path / "b.usda")
    man = tmp_path / "m.toml"
    man.write_text('[[assets]]\nstage = "a.usda"\noptions = { frames = 0 }\n')
    code, out, err = cli("turntable", "--manifest", man, "-o", tmp_path / "o")
    assert (code, out) == (2, "")
    assert err == (f"hierusd turntable: error: {man}:assets[0]: options of {tmp_path / 'a.usda'}: "
                   f"--frames must be a whole number >= 1, got 0\n")
    man.write_text('[[assets]]\nstage = "a.usda"\nname = "x"\n[[assets]]\nstage = "b.usda"\nname = "x"\n')
    code, out, err = cli("turntable", "--manifest", man, "-o", tmp_path / "o")
    assert code == 2 and "asset name 'x' is also the name of" in err and err.count("\n") == 1
