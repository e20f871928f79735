"""``hierusd`` entry point: the command table, error policy and exit codes. L5."""
from __future__ import annotations

import argparse
import importlib
import os
import signal
import sys
import traceback

from hierusd import WRITE_ERRNOS, __version__
from hierusd.errors import HierusdError, InputError

from ._console import Console

#: Every subcommand, in --help order: the command's name is its module, ``cli/<name>.py``.
#: Listed here, not found by listing the folder, so that a command exists exactly when it is
#: in this table (an unlistable folder cannot hide one) and a module that fails to import
#: fails loudly instead of vanishing from --help.
COMMANDS = ("convert", "table", "build", "pose", "animate", "tree", "xforms", "flatten", "check",
            "render", "turntable", "diff", "poser", "warmup")


def _command_modules(only: str | None = None):
    """(name, module) of every command, or only `only`; an import failure propagates (it is a bug)."""
    names = [n for n in COMMANDS if only is None or n == only]
    return [(n, importlib.import_module(f"hierusd.cli.{n}")) for n in names]


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread like Ctrl-C, so that the same clean-up runs (temporaries removed)."""


def _on_sigterm(signum, frame):
    raise Terminated()


#: the C stack the command line asks for (soft limit), so that USD can open deeply nested stages
#: (its composition recurses per level): 8 MiB, a common default, stops near 60,000 levels
STACK_BYTES = 64 << 20


def _raise_stack_limit() -> None:
    try:
        import resource

        soft, hard = resource.getrlimit(resource.RLIMIT_STACK)
        want = STACK_BYTES if hard == resource.RLIM_INFINITY else min(STACK_BYTES, hard)
        if soft != resource.RLIM_INFINITY and soft < want:
            resource.setrlimit(resource.RLIMIT_STACK, (want, hard))
    except (ImportError, ValueError, OSError):  # not POSIX, or not allowed: keep what there is
        pass


class _Parser(argparse.ArgumentParser):
    """
    Usage mistakes are one line naming the subcommand, exit code 2 (no usage dump).

    Option abbreviations are off for every parser (``--azimut`` is an unknown option, not
    ``--azimuth``): a prefix that works today would stop working, or change meaning, when an
    option sharing it is added. The subcommands' parsers are made by this class too.
    """

    def __init__(self, *args, **kwargs):
        kwargs["allow_abbrev"] = False
        super().__init__(*args, **kwargs)

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


def _unknown_command(word: str) -> str:
    """The usage error for a first word that is no command, with the closest commands (difflib)."""
    import difflib

    close = difflib.get_close_matches(word, COMMANDS, n=3, cutoff=0.6)
    hint = f"; did you mean {' or '.join(repr(c) for c in close)}?" if close else ""
    return f"hierusd: error: unknown command {word!r}{hint} (see 'hierusd --help')\n"


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """
    The ``hierusd`` parser with every subcommand, or only `command` (when it names one).

    Running a command needs only its own module: ``hierusd turntable ...`` does not import
    the other commands' modules (and what they import), which is most of a short run's
    start-up. Help, usage errors and unknown commands build the full parser.
    """
    parser = _Parser(
        prog="hierusd",
        description="Symbol/instance tables and articulated models to USD; inspect composed transforms; "
                    "render stages and turntables headless.",
    )
    parser.add_argument("--version", action="version", version=f"hierusd {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, mod in _command_modules(command):
        p = mod.register(sub)
        p.set_defaults(_run=mod.run, _name=name, _parser=p)
        p.add_argument("-q", "--quiet", action="count", default=0, help="only errors on stderr")
        p.add_argument("-v", "--verbose", action="count", default=0, help="more messages on stderr")
    return parser


def main(argv: list[str] | None = None, out=None, err=None) -> int:
    """
    Run the command line with `argv`; return the exit code.

    Exit codes: 0 ok, 2 bad input or usage (or a file that cannot be written: a full disk, no
    permission), 1 internal failure (traceback shown), 130 interrupted, 143 terminated (SIGTERM).
    """
    out = out if out is not None else sys.stdout
    err = err if err is not None else sys.stderr
    argv = list(sys.argv[1:] if argv is None else argv)
    command = argv[0] if argv and argv[0] in COMMANDS else None
    if argv and command is None and not argv[0].startswith("-"):
        err.write(_unknown_command(argv[0]))
        return 2
    try:
        parser = build_parser(command)
    except KeyboardInterrupt:  # Ctrl-C while the command's modules load
        err.write("hierusd: error: interrupted\n")
        return 130
    except Exception:  # a command module that cannot be imported: a broken install or a bug
        err.write(traceback.format_exc())
        err.write("hierusd: error: internal error (a bug in hierusd; please report it with the traceback above)\n")
        return 1
    old_out, old_err = sys.stdout, sys.stderr
    try:
        sys.stdout, sys.stderr = out, err  # argparse writes help/usage to these
        try:
            args, extra = parser.parse_known_args(argv)
            if extra:
                (getattr(args, "_parser", None) or parser).error(f"unrecognized arguments: {' '.join(extra)}")
        except SystemExit as exc:
            return int(exc.code or 0)
    finally:
        sys.stdout, sys.stderr = old_out, old_err
    if not getattr(args, "command", None):
        parser.print_help(err)
        return 2
    args._argv = argv  # the command line as given (a report shows it)
    console = Console(f"hierusd {args._name}", verbosity=args.verbose - args.quiet, out=out, err=err)
    try:
        try:
            return int(args._run(args, console) or 0)
        finally:
            _say_usd_diagnostics(console)
    except InputError as exc:
        console.error(str(exc))
        return 2
    except KeyboardInterrupt as exc:
        if isinstance(exc, Terminated):
            console.error("terminated")
            return 143
        console.error("interrupted")
        return 130
    except BrokenPipeError:
        return 0
    except HierusdError as exc:
        console.error(str(exc))
        return 1
    except OSError as exc:
        if exc.errno in WRITE_ERRNOS:  # a full disk, no permission, an I/O error: the machine's problem
            console.error(f"{exc.filename}: {_reason(exc)}" if exc.filename else
                          f"cannot write the output: {_reason(exc)}")  # stdout (the other writers name their file)
            return 2
        err.write(traceback.format_exc())
        console.error("internal error (a bug in hierusd; please report it with the traceback above)")
        return 1
    except Exception:  # a bug: show it
        err.write(traceback.format_exc())
        console.error("internal error (a bug in hierusd; please report it with the traceback above)")
        return 1


def _say_usd_diagnostics(console) -> None:
    """
    USD's own diagnostics of the command (captured, not printed by USD), one warning line each; one about
    a prim the command has warned about already (``a.usda:</PI>: ...``) is shown only with -v.
    """
    from hierusd import take_usd_diagnostics

    for line in take_usd_diagnostics():
        cut = line.find(">: ")
        where = line[:cut + 3] if cut > 0 and ":<" in line[:cut] else None
        if where and any(w.startswith(where) for w in console.warned):
            console.debug(f"{console.prog}: warning: {line}")
        else:
            console.warn(line)


def _reason(exc: OSError) -> str:
    text = exc.strerror or str(exc)
    return text[:1].lower() + text[1:]


def entry() -> None:
    """
    Console-script entry: restores SIGPIPE so ``hierusd xforms big.usda | head`` is quiet (the poser
    ignores it again: a vanished browser is routine there), turns SIGTERM into a clean stop (exit
    143, temporaries removed, as Ctrl-C), and asks for a C stack deep stages fit in.
    """
    if hasattr(signal, "SIGPIPE"):
        signal.signal(signal.SIGPIPE, signal.SIG_DFL)
    signal.signal(signal.SIGTERM, _on_sigterm)
    _raise_stack_limit()
    leave(main())


def leave(code: int) -> None:
    """
    End the process with `code` once the command's work is written, without the interpreter's teardown.

    After a render, the teardown is numba's and USD's registries freeing themselves, a
    noticeable part of a short command that every script and CI job waits for. The exit handlers
    still run (temporary folders, multiprocessing), and output is flushed; only the
    freeing of modules is skipped. With another non-daemon thread still running, the
    ordinary exit waits for it, as Python does.
    """
    import atexit
    import threading

    if any(t.is_alive() and not t.daemon for t in threading.enumerate() if t is not threading.main_thread()):
        sys.exit(code)
    try:
        atexit._run_exitfuncs()
    finally:
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except OSError as exc:  # stdout on a full disk: the data did not arrive, say so (exit 2)
                if stream is sys.stdout and exc.errno in WRITE_ERRNOS and code == 0:
                    code = 2
                    try:
                        sys.stderr.write(f"hierusd: error: cannot write the output: {_reason(exc)}\n")
                        sys.stderr.flush()
                    except (OSError, ValueError):
                        pass
            except ValueError:  # a closed stream: nothing more to say there
                pass
        os._exit(code)


if __name__ == "__main__":
    entry()
