"""The command table of cli/main.py: every command is listed explicitly, whatever the cli/ folder lets us see,
and a command module that cannot be imported fails loudly instead of vanishing."""
import io
import subprocess
import sys
import textwrap

import pytest

from hierusd.cli.main import COMMANDS, main

THIRTEEN = ("convert", "table", "build", "pose", "animate", "tree", "xforms", "flatten", "check", "render",
            "turntable", "diff", "poser", "warmup")


def test_help_lists_the_thirteen_commands_in_order():
    out, err = io.StringIO(), io.StringIO()
    assert main(["--help"], out=out, err=err) == 0
    listed = [line.split()[0] for line in out.getvalue().splitlines() if line.startswith("    ") and line.split()
              and line.split()[0] in THIRTEEN and line.startswith("    " + line.split()[0])]
    assert tuple(listed) == THIRTEEN == COMMANDS


def test_commands_work_when_the_cli_folder_cannot_be_listed():
    """Listing the folder (pkgutil) is not how commands are found: with os.scandir / os.listdir failing, diff runs."""
    code = textwrap.dedent("""
        import io, os, pkgutil
        def refuse(*a, **k):
            raise PermissionError(13, "Permission denied")
        os.scandir = os.listdir = refuse
        pkgutil.iter_modules = refuse
        from hierusd.cli.main import main
        out, err = io.StringIO(), io.StringIO()
        rc = main(["diff", "--help"], out=out, err=err)
        print(rc, "usage: hierusd diff" in out.getvalue())
    """)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["0", "True"]


@pytest.mark.parametrize("argv", [["render", "--help"], ["--help"]])
def test_a_command_module_that_fails_to_import_is_an_internal_error(monkeypatch, argv):
    import importlib

    real = importlib.import_module

    def broken(name, *a, **k):
        if name == "hierusd.cli.render":
            raise ImportError("cannot import name 'render_stage' from 'hierusd' (a broken install)")
        return real(name, *a, **k)

    monkeypatch.setattr(importlib, "import_module", broken)
    out, err = io.StringIO(), io.StringIO()
    assert main(argv, out=out, err=err) == 1
    text = err.getvalue()
    assert "ImportError: cannot import name 'render_stage'" in text  # the traceback, not a silent omission
    assert text.endswith("hierusd: error: internal error (a bug in hierusd; please report it with the "
                         "traceback above)\n")
    assert out.getvalue() == ""


@pytest.mark.parametrize("word, hint", [("rendr", "; did you mean 'render'?"), ("turntabel", "; did you mean 'turntable'?"),
                                        ("xform", "; did you mean 'xforms'?"), ("zzz", "")])
def test_a_mistyped_command_gets_did_you_mean(word, hint):
    out, err = io.StringIO(), io.StringIO()
    assert main([word, "x.usda"], out=out, err=err) == 2
    assert out.getvalue() == ""
    assert err.getvalue() == f"hierusd: error: unknown command {word!r}{hint} (see 'hierusd --help')\n"


@pytest.mark.parametrize("argv, unknown", [(["render", "s.usda", "-o", "x.png", "--azimut", "3"], "--azimut 3"),
                                           (["turntable", "s.usda", "-o", "o", "--frame", "3"], "--frame 3"),
                                           (["check", "s.usda", "--warn"], "--warn")])
def test_option_abbreviations_are_not_accepted(argv, unknown):
    """--azimut is not --azimuth: a prefix would change meaning the day an option sharing it is added."""
    out, err = io.StringIO(), io.StringIO()
    assert main(argv, out=out, err=err) == 2
    assert err.getvalue() == (f"hierusd {argv[0]}: error: unrecognized arguments: {unknown} "
                              f"(see 'hierusd {argv[0]} --help')\n")
