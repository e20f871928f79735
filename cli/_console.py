"""Messages and progress on stderr; data on stdout. L5."""
from __future__ import annotations

import os
import sys
import time
from typing import Iterable, Iterator, TypeVar

T = TypeVar("T")


class Console:
    """
    Where a subcommand talks to the user.

    Parameters
    ----------
    prog : str
      ``"hierusd convert"``: prefixes errors and warnings.
    verbosity : int
      -1 quiet (errors only), 0 normal, 1 verbose.
    out, err : text streams
      Data goes to `out`, messages and progress to `err`.
    """

    def __init__(self, prog: str = "hierusd", verbosity: int = 0, out=None, err=None):
        self.prog = prog
        self.verbosity = verbosity
        self.out = out if out is not None else sys.stdout
        self.err = err if err is not None else sys.stderr
        self.warned: list[str] = []  # the warnings said, in order (USD's copy of one is not said again)

    # data ---------------------------------------------------------------
    def print(self, text: str = "") -> None:
        """A line of data on stdout."""
        self.out.write(text + "\n")

    def write(self, text: str) -> None:
        self.out.write(text)

    # messages -----------------------------------------------------------
    def info(self, text: str) -> None:
        if self.verbosity >= 0:
            self.err.write(text + "\n")

    def debug(self, text: str) -> None:
        if self.verbosity >= 1:
            self.err.write(text + "\n")

    def warn(self, text: str) -> None:
        self.warned.append(text)
        if self.verbosity >= 0:
            self.err.write(f"{self.prog}: warning: {text}\n")

    def error(self, text: str) -> None:
        self.err.write(f"{self.prog}: error: {text}\n")

    # progress -----------------------------------------------------------
    @property
    def interactive(self) -> bool:
        """A bar is drawn only on a terminal, outside CI."""
        isatty = getattr(self.err, "isatty", lambda: False)()
        return bool(isatty) and not os.environ.get("CI")

    def progress(self, items: Iterable[T], total: int | None = None, label: str = "item") -> Iterator[T]:
        """
        Yield `items`, showing a bar on a terminal or ``label i/n ok`` lines otherwise.

        Quiet mode shows nothing.
        """
        if total is None:
            try:
                total = len(items)  # type: ignore[arg-type]
            except TypeError:
                total = None
        start = time.monotonic()
        i = 0
        for i, item in enumerate(items, 1):
            yield item
            self.step(i, total, label, start)
        if self.interactive and self.verbosity >= 0 and i:
            self.err.write("\n")

    def step(self, i: int, total: int | None, label: str, start: float | None = None, status: str = "ok") -> None:
        """Report item `i` of `total` finished with `status`."""
        if self.verbosity < 0:
            return
        of = f"/{total}" if total else ""
        if self.interactive:
            width = 30
            frac = (i / total) if total else 0.0
            bar = "#" * int(frac * width) + "-" * (width - int(frac * width))
            eta = ""
            if start is not None and total and i:
                el = time.monotonic() - start
                eta = f" {el:5.1f}s, eta {el / i * (total - i):5.1f}s"
            self.err.write(f"\r{label} [{bar}] {i}{of}{eta}")
            self.err.flush()
        else:
            self.err.write(f"{label} {i}{of} {status}\n")
