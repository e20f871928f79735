"""Batch turntables: inputs, shards, fault isolation, resume, determinism across jobs, reports."""
import json
import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from hierusd import InputError
from hierusd.batch import collect_stages, parse_shard, select_shard

ROOT = Path(__file__).resolve().parent.parent

# ------------------------------------------------------------------------------ inputs and shards


def test_collect_stages_paths_globs_manifest(tmp_path):
    (tmp_path / "a").mkdir()
    for name in ("a/one.usda", "a/two.usda", "three.usdc", "notes.txt"):
        (tmp_path / name).write_text("#usda 1.0\n")
    man = tmp_path / "list.txt"
    man.write_text("# assets for CI\n\na/*.usda   # both\nthree.usdc\n")
    got = collect_stages([str(tmp_path / "a/one.usda"), str(tmp_path / "missing.usda")], [man])
    want = sorted(os.path.normpath(str(tmp_path / p)) for p in ("a/one.usda", "a/two.usda", "three.usdc",
                                                                  "missing.usda"))
    assert got == want  # de-duplicated, sorted; a plain missing path is kept (it fails alone later)
    rec = collect_stages([str(tmp_path / "**/*.usd*")])
    assert [Path(p).name for p in rec] == ["one.usda", "two.usda", "three.usdc"]


def test_collect_stages_glob_without_match_names_the_manifest_line(tmp_path):
    man = tmp_path / "m.txt"
    man.write_text("ok.usda\n\nnothing/*.usda\n")
    with pytest.raises(InputError) as e:
        collect_stages([], [man])
    assert str(e.value) == f"{man}:3: {os.path.normpath(str(tmp_path / 'nothing/*.usda'))}: the pattern matches no file"
    with pytest.raises(InputError, match="no such manifest file"):
        collect_stages([], [tmp_path / "absent.txt"])
    with pytest.raises(InputError, match="matches no file"):
        collect_stages([str(tmp_path / "*.nothing")])


@pytest.mark.parametrize("text", ["", "3", "0/3", "4/3", "a/b", "1/0", "1/2/3", "-1/3"])
def test_parse_shard_rejects(text):
    with pytest.raises(InputError, match="--shard"):
        parse_shard(text)


def test_shards_partition_the_set():
    names = [f"asset{i:02d}" for i in range(17)]
    for n in (1, 2, 3, 5, 17, 20):
        shards = [select_shard(list(reversed(names)), (k, n)) for k in range(1, n + 1)]
        flat = [x for s in shards for x in s]
        assert sorted(flat) == sorted(names) and len(flat) == len(set(flat))  # union = all, no overlap
        assert max(map(len, shards)) - min(map(len, shards)) <= 1
        # deterministic whatever the input order
        assert shards == [select_shard(names, (k, n)) for k in range(1, n + 1)]
    assert parse_shard("2/3") == (2, 3)
