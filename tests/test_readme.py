"""The README stays true: every `$ command` in its console blocks runs, and prints what it shows."""
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"


def console_steps():
    """(command, expected output lines) for each `$ ` line of the ```console blocks, in order."""
    steps = []
    for block in re.findall(r"```console\n(.*?)```", README.read_text(), re.S):
        for line in block.splitlines():
            if line.startswith("$ "):
                steps.append([line[2:], []])
            elif line.strip() and steps:
                steps[-1][1].append(line)
    return steps


def test_readme_has_the_two_commands():
    text = README.read_text()
    assert "make demo" in text and "make test" in text


def test_readme_console_blocks_run_as_shown(tmp_path):
    steps = console_steps()
    assert len(steps) >= 15
    (tmp_path / "samples").symlink_to(ROOT / "samples")
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}")
    env.pop("HIERUSD_SCHEDULER", None)
    for cmd, expected in steps:
        r = subprocess.run(["bash", "-c", cmd], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
        output = (r.stdout + r.stderr).splitlines()
        wants_error = any(": error: " in e for e in expected)
        assert r.returncode == (2 if wants_error else 0), f"{cmd!r} exited {r.returncode}:\n{r.stdout}{r.stderr}"
        for e in expected:
            assert e in output, f"{cmd!r} did not print {e!r}; it printed:\n" + "\n".join(output)


def test_readme_python_blocks_run(tmp_path):
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), re.S)
    assert len(blocks) >= 2
    (tmp_path / "samples").symlink_to(ROOT / "samples")
    for code in blocks:
        r = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, f"README block failed:\n{code}\n{r.stderr}"
