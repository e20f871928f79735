"""Atomic output: all or nothing, and the usual file mode."""
import os

import pytest

from hierusd._fs import atomic_path, write_text_atomic


def test_success_replaces_target(tmp_path):
    target = tmp_path / "a.txt"
    target.write_text("old")
    write_text_atomic(target, "new")
    assert target.read_text() == "new"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt"]


def test_failure_leaves_target_and_no_temp(tmp_path):
    target = tmp_path / "a.txt"
    target.write_text("old")
    with pytest.raises(RuntimeError):
        with atomic_path(target) as tmp:
            tmp.write_text("half")
            raise RuntimeError("boom")
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt"]


def test_mode_follows_umask(tmp_path):
    old = os.umask(0o022)
    try:
        target = tmp_path / "b.txt"
        write_text_atomic(target, "x")
        assert target.stat().st_mode & 0o777 == 0o644
    finally:
        os.umask(old)


def test_temporary_keeps_extension(tmp_path):
    with atomic_path(tmp_path / "img.png") as tmp:
        assert tmp.suffix == ".png" and tmp.parent == tmp_path
        tmp.write_bytes(b"")


def test_a_refused_write_is_one_line_and_the_target_stays(tmp_path, monkeypatch):
    from hierusd import InputError
    from hierusd._fs import write_bytes_atomic

    target = tmp_path / "a.bin"
    target.write_bytes(b"old")
    monkeypatch.setenv("HIERUSD_FAULT", "enospc:5")  # the disk fills after 5 bytes
    with pytest.raises(InputError) as e:
        write_bytes_atomic(target, b"0123456789")
    assert str(e.value) == f"{target}: cannot write: no space left on device" and e.value.errno == 28
    assert target.read_bytes() == b"old" and sorted(p.name for p in tmp_path.iterdir()) == ["a.bin"]
    monkeypatch.delenv("HIERUSD_FAULT")
    write_bytes_atomic(target, b"0123456789")
    assert target.read_bytes() == b"0123456789"


def test_stale_temporaries_of_dead_processes_are_swept(tmp_path):
    import subprocess
    import sys

    from hierusd._fs import sweep_stale_temporaries, temp_path

    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    pid = int(dead.stdout)
    mine = temp_path(tmp_path / "x.png")
    theirs = mine.with_name(mine.name.replace(f"-{os.getpid()}-", f"-{pid}-"))
    other_host = mine.with_name(mine.name.replace(mine.name.split(".")[2][:8], "00000000"))
    for p in (mine, theirs, other_host):
        p.write_bytes(b"half")
    (tmp_path / ".notes.txt").write_text("a user's file")
    assert sweep_stale_temporaries(tmp_path, force=True) == [theirs]
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([mine.name, other_host.name, ".notes.txt"])


def test_an_output_may_not_be_an_input_by_any_name(tmp_path):
    from hierusd import InputError, check_not_input

    a = tmp_path / "a.usda"
    a.write_text("#usda 1.0\n")
    os.link(a, tmp_path / "hard.usda")
    (tmp_path / "soft.usda").symlink_to(a)
    for out in (a, tmp_path / "hard.usda", tmp_path / "soft.usda", tmp_path / "sub" / ".." / "a.usda"):
        with pytest.raises(InputError, match="an output never replaces an input"):
            check_not_input(out, [(a, "the stage")])
    check_not_input(tmp_path / "b.usda", [(a, "the stage"), (None, "nothing")])
