"""
Batch reports: each asset's outcome, the batch's summary, its JSON and JUnit forms. L4.

:func:`hierusd.batch.run.batch_turntables` fills one :class:`AssetReport` per asset from its
units' results and returns them in a :class:`BatchReport`: the exit code of the run, the
``--json`` document (:meth:`BatchReport.to_dict`) and the CI report
(:meth:`BatchReport.write_junit`: a test case per asset render and per golden frame).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from .._fs import write_text_atomic
from .._types import PathLike
from .._version import __version__


@dataclass
class AssetReport:
    """
    One asset's outcome.

    Attributes
    ----------
    name, stage, out_dir : str
    status : {"ok", "failed", "golden-failed", "skipped"}
      ``skipped``: nothing to draw (a camera-only or empty layer); said, never failing the batch.
    frames : int
      Frames in the turntable.
    rendered, kept : int
      Frames rendered in this run / reused by resume.
    outputs : dict
      Paths of the camera layer, record, GIF, contact sheet.
    checks : list of dict
      Golden checks (see :class:`hierusd.turntable.render.FrameCheck`).
    error, error_kind, traceback : str
      Why it failed (``error_kind`` is ``input``, ``internal``, ``crash``, ``timeout``, or ``empty``
      for a skipped asset).
    seconds : float
      Sum of the asset's unit times.
    options : dict
      Its own options (a manifest's), over the batch's.
    option_changes : list of str
      Options that differ from its goldens' record (``frames 8 -> 12``).
    usd_diagnostics : list of str
      USD's own warnings while it was read, one line each.
    warnings : list of str
      What went right only the second time: frames ``resume`` found unreadable and rendered again.
    """

    name: str
    stage: str
    out_dir: str
    frames: int
    status: str = "ok"
    rendered: int = 0
    kept: int = 0
    outputs: dict = field(default_factory=dict)
    checks: list = field(default_factory=list)
    error: str = ""
    error_kind: str = ""
    traceback: str = ""
    seconds: float = 0.0
    options: dict = field(default_factory=dict)
    option_changes: list = field(default_factory=list)
    usd_diagnostics: list = field(default_factory=list)
    warnings: list = field(default_factory=list)

    @property
    def failed_checks(self) -> list:
        return [c for c in self.checks if c["status"] in ("fail", "missing")]


@dataclass
class BatchReport:
    """
    The outcome of :func:`hierusd.batch.run.batch_turntables`.

    Attributes
    ----------
    assets : list of AssetReport
      In name order.
    skipped : list of str
      Stages outside this shard.
    jobs : int
    shard : (int, int) or None
    seconds : float
      Wall time.
    stale_goldens : list of str
      Golden asset folders no asset of the batch uses (a removed or renamed asset); said by the
      first shard only.
    options : dict
      The batch's :class:`TurntableOptions` as a dict (the thresholds, for the report).
    skipped_layers : list of (str, str)
      Layers discovery left out, with why (:func:`hierusd.batch.discover.find_assets`).
    """

    assets: list
    skipped: list = field(default_factory=list)
    jobs: int = 1
    shard: tuple | None = None
    seconds: float = 0.0
    stale_goldens: list = field(default_factory=list)
    options: dict = field(default_factory=dict)
    skipped_layers: list = field(default_factory=list)

    @property
    def failed(self) -> list:
        return [a for a in self.assets if a.status not in ("ok", "skipped")]

    @property
    def exit_code(self) -> int:
        """0 all ok; 2 some stage was bad input; otherwise 1 if a render crashed or a golden check failed."""
        if any(a.error_kind == "input" for a in self.assets):
            return 2
        return 1 if self.failed else 0

    @property
    def frames_rendered(self) -> int:
        return sum(a.rendered for a in self.assets)

    def to_dict(self) -> dict:
        return {
            "hierusd": __version__,
            "jobs": self.jobs,
            "shard": None if self.shard is None else f"{self.shard[0]}/{self.shard[1]}",
            "seconds": round(self.seconds, 3),
            "summary": {
                "assets": len(self.assets),
                "ok": sum(a.status == "ok" for a in self.assets),
                "failed": len(self.failed),
                "frames": sum(a.frames for a in self.assets),
                "rendered": self.frames_rendered,
                "kept": sum(a.kept for a in self.assets),
                "golden_checks": sum(len(a.checks) for a in self.assets),
                "golden_failed": sum(len(a.failed_checks) for a in self.assets),
                "skipped_by_shard": len(self.skipped),
                "skipped": sum(a.status == "skipped" for a in self.assets),
                "stale_goldens": len(self.stale_goldens),
            },
            "assets": [{
                "name": a.name, "stage": a.stage, "out_dir": a.out_dir, "status": a.status,
                "frames": a.frames, "rendered": a.rendered, "kept": a.kept, "outputs": a.outputs,
                "golden": a.checks, "error": a.error or None, "error_kind": a.error_kind or None,
                "seconds": round(a.seconds, 3), "options": a.options, "option_changes": a.option_changes,
                "usd_diagnostics": a.usd_diagnostics, "warnings": list(a.warnings),
            } for a in self.assets],
            "stale_goldens": list(self.stale_goldens),
            "skipped_layers": [{"stage": s, "reason": r} for s, r in self.skipped_layers],
            "options": self.options,
        }

    def write_report(self, folder: PathLike, *, command: str = "") -> Path:
        """The run's review: ``folder/index.html`` (self-contained) and ``folder/summary.md``
        (:func:`hierusd.turntable.review.write_report`)."""
        from ..turntable.review import write_report  # start-up: only with --report

        return write_report(self.to_dict(), folder, command=command)

    def write_junit(self, path: PathLike) -> Path:
        """
        A JUnit XML report: one test case per asset render, one per frame golden check.

        Failed renders are ``<error>`` (crash, internal) or ``<failure>`` (bad input), failed
        golden checks ``<failure>``; written atomically.
        """
        import xml.etree.ElementTree as ET

        cases = []
        for a in self.assets:
            cls = f"hierusd.turntable.{a.name}"
            c = ET.Element("testcase", classname=cls, name="render", time=f"{a.seconds:.3f}")
            c.set("file", a.stage)
            if a.status == "skipped":
                ET.SubElement(c, "skipped", message=a.error)
            elif a.error:
                tag = "failure" if a.error_kind == "input" else "error"
                e = ET.SubElement(c, tag, message=a.error, type=a.error_kind)
                e.text = a.traceback or a.error
            else:
                out = ET.SubElement(c, "system-out")
                out.text = f"{a.frames} frames ({a.rendered} rendered, {a.kept} kept) in {a.out_dir}"
            cases.append(c)
            for chk in a.checks:
                cc = ET.Element("testcase", classname=cls, name=f"golden frame {chk['frame']}", time="0")
                cc.set("file", chk["path"])
                if chk["status"] in ("fail", "missing"):
                    e = ET.SubElement(cc, "failure", message=chk["message"] or chk["status"], type=chk["status"])
                    e.text = f"{chk['path']} vs {chk['golden']}: {chk['message']}" + (
                        f"\ndiff image: {chk['diff']}" if chk.get("diff") else "") + (
                        f"\ngolden | new | difference: {chk['triplet']}" if chk.get("triplet") else "")
                cases.append(cc)
        for g in self.stale_goldens:
            cc = ET.Element("testcase", classname=f"hierusd.turntable.{g}", name="stale golden", time="0")
            ET.SubElement(cc, "skipped", message=f"golden folder {g} is used by no asset of this run "
                                                 f"(removed or renamed?)")
            cases.append(cc)
        failures = sum(1 for c in cases if c.find("failure") is not None)
        errors = sum(1 for c in cases if c.find("error") is not None)
        skipped = sum(1 for c in cases if c.find("skipped") is not None)
        suite = ET.Element("testsuite", name="hierusd turntable", tests=str(len(cases)), failures=str(failures),
                           errors=str(errors), skipped=str(skipped), time=f"{self.seconds:.3f}")
        suite.extend(cases)
        root = ET.Element("testsuites", name="hierusd", tests=str(len(cases)), failures=str(failures),
                          errors=str(errors), time=f"{self.seconds:.3f}")
        root.append(suite)
        ET.indent(root)
        text = '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"
        write_text_atomic(path, text)
        return Path(path)
