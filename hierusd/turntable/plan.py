"""
Turntable options and plans: what a turntable will write, decided before any rendering. L4.

:class:`TurntableOptions` holds everything that decides a turntable's outputs, checked
when it is made (the frame pattern against the frame count, among the rest), and
:func:`plan_turntable` turns options and a stage path into a :class:`TurntablePlan`: the
asset name, the output folder, the frame file names and numbers. Plain values, no stage
and no rendering, so a batch's parent can plan every asset before its workers start;
:mod:`hierusd.turntable.render` renders and finishes what is planned here.
"""
from __future__ import annotations

import math
import os
import re
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Sequence

from .._fs import may_access
from .._types import PathLike
from ..errors import InputError
from ..geometry.drawlist import MAX_AA, MAX_SAMPLES, MAX_SIZE, frame_size_problem
from ..geometry.looks import LIGHTING_MODES as LIGHT_MODES
from ..usd.stageio import AUTO_TIME
from .golden import Thresholds

FRAME_EXTENSIONS = (".png", ".exr")
DEFAULT_PATTERN = "{name}.####.{ext}"
#: How the orbit camera's one distance is chosen (:func:`hierusd.geometry.camera.orbit_distance`).
FITS = ("box", "sphere")
RECORD_SUFFIX = ".turntable.json"
CAMERA_SUFFIX = ".turntable.usda"
#: --gif / --webp hold every frame in memory: frames x width x height at most this (about 1 GB of RGBA)
MAX_ANIMATION_PIXELS = 1 << 28

# ---------------------------------------------------------------------------------------------
# options


@dataclass(frozen=True)
class TurntableOptions:
    """
    Everything that decides a turntable's outputs; plain values, picklable and JSON-able.

    Attributes
    ----------
    frames : int
      Number of views on the orbit (>= 1); view i is at azimuth ``start_azimuth + 360 * i / frames``
      degrees. The camera distance does not depend on it (see `fit`).
    elevation : float
      Camera elevation above the horizontal plane, in degrees (-89..89).
    start_azimuth : float
      Azimuth of the first view, in degrees; positive azimuth turns the camera counter-clockwise
      about the up axis seen from above (right-handed about +up), from the front (+Z of a Y-up
      stage, -Y of a Z-up one) towards +X.
    fit : {"box", "sphere"}
      The one camera distance of every view: ``"box"`` the tightest that keeps the world bound's
      corners in view from every azimuth of the orbit; ``"sphere"`` the bound's sphere (looser).
      See :func:`hierusd.geometry.camera.orbit_distance`.
    padding : float
      Room around the bound, a fraction of the frame (0.1: the bound reaches 1 / 1.1 of it).
    size : (int, int)
      Image width and height in pixels.
    time : float, None or "auto"
      Time code the asset is shown at on every frame: None is the default time (the
      unanimated values); ``"auto"`` (the default) is the stage's startTimeCode when it
      authors a time range, else the default time, as ``hierusd render`` picks it (see
      :func:`hierusd.render.stage.render_time`), so a stage whose geometry exists only as time
      samples is not empty. Ignored with `animate`.
    animate : bool
      Play the stage's time range while turning: frame i is shown at time
      ``start + (end - start) * i / (frames - 1)``, extracted per time.
    pattern : str or None
      Frame file names: ``{name}`` is the asset's name and one run of ``#`` the zero-padded
      frame number, e.g. ``"{name}.####.png"``. None: ``{name}.####.<fmt>``.
    fmt : {"png", "exr"}
      Frame format when `pattern` is None.
    start_frame : int
      Number of the first frame (default 1).
    fov : float
      Vertical field of view of the orbit camera, in degrees.
    aa : int
      Supersampling factor per axis passed to the rasteriser.
    background : (4,) float or None
      Linear RGBA background (None: the rasteriser's default).
    gif, sheet : bool
      Also write the animated ``NAME.gif`` and the labelled contact sheet ``NAME.sheet.png``.
    webp : bool
      Also write the animated ``NAME.webp`` (lossless, full colour: the GIF has 256 colours).
    fps : float
      Frames per second of the GIF and WebP.
    sheet_tile : int
      Largest side of a contact-sheet tile in pixels: bigger frames are box-filtered down
      by a whole factor (in linear light) so a 36-frame sheet stays small (default 256).
    sheet_columns : int or None
      Contact-sheet columns (None: about square).
    golden : str or None
      Folder of approved frames (same file names); every frame is compared with its golden.
    update_golden : bool
      Write the produced frames into `golden` instead of comparing.
    thresholds : Thresholds
    lights : {"auto", "stage", "camera", "studio", "none"}
      How the asset is lit (see :mod:`hierusd.raster.lighting`): ``auto`` is the stage's UsdLux
      lights when it has any, else usdview's camera light.
    """

    frames: int = 36
    elevation: float = 20.0
    start_azimuth: float = 0.0
    fit: str = "box"
    padding: float = 0.1
    size: tuple = (512, 512)
    time: float | str | None = AUTO_TIME
    animate: bool = False
    pattern: str | None = None
    fmt: str = "png"
    start_frame: int = 1
    fov: float = 40.0
    aa: int = 1
    background: tuple | None = None
    gif: bool = False
    webp: bool = False
    sheet: bool = False
    fps: float = 12.0
    sheet_tile: int = 256
    sheet_columns: int | None = None
    golden: str | None = None
    update_golden: bool = False
    thresholds: Thresholds = field(default_factory=Thresholds)
    lights: str = "auto"

    def __post_init__(self):
        if not isinstance(self.frames, int) or isinstance(self.frames, bool) or self.frames < 1:
            raise InputError(None, None, f"--frames must be a whole number >= 1, got {self.frames!r}")
        if self.frames > 100000:
            raise InputError(None, None, f"--frames must be at most 100000, got {self.frames}")
        if not (math.isfinite(self.elevation) and -89.0 <= self.elevation <= 89.0):
            raise InputError(None, None, f"--elevation must be between -89 and 89 degrees, got {self.elevation}")
        if not (isinstance(self.start_azimuth, (int, float)) and math.isfinite(self.start_azimuth)):
            raise InputError(None, None, f"--start-azimuth must be a finite number of degrees, got {self.start_azimuth!r}")
        if self.fit not in FITS:
            raise InputError(None, None, f"--fit must be one of {', '.join(FITS)}, got {self.fit!r}")
        if not (isinstance(self.padding, (int, float)) and math.isfinite(self.padding) and 0 <= self.padding <= 10):
            raise InputError(None, None, f"--padding must be a number in 0..10 (a fraction of the frame), "
                                         f"got {self.padding!r}")
        size = tuple(int(v) for v in self.size)
        if len(size) != 2 or min(size) < 1:
            raise InputError(None, None, f"--size must be two positive integers, got {self.size!r}")
        if max(size) > MAX_SIZE:
            raise InputError(None, None, f"--size must be at most {MAX_SIZE} per side, got {size[0]}x{size[1]}")
        object.__setattr__(self, "size", size)
        if self.fmt not in ("png", "exr"):
            raise InputError(None, None, f"--format must be png or exr, got {self.fmt!r}")
        if not (math.isfinite(self.fov) and 1.0 <= self.fov <= 170.0):
            raise InputError(None, None, f"--fov must be between 1 and 170 degrees, got {self.fov}")
        if not isinstance(self.aa, int) or isinstance(self.aa, bool) or not 1 <= self.aa <= MAX_AA:
            raise InputError(None, None, f"--aa must be a whole number 1..{MAX_AA}, got {self.aa!r}")
        problem = frame_size_problem(size[0], size[1], self.aa)  # before anything is allocated
        if problem:
            raise InputError(None, None, f"--size {size[0]}x{size[1]} --aa {self.aa}: {problem}")
        if not (math.isfinite(self.fps) and self.fps > 0):
            raise InputError(None, None, f"--fps must be > 0, got {self.fps}")
        if self.start_frame < 0:
            raise InputError(None, None, f"--start-frame must be >= 0, got {self.start_frame}")
        if self.background is not None:
            bg = tuple(float(v) for v in self.background)
            if len(bg) == 3:
                bg = bg + (1.0,)
            if len(bg) != 4:
                raise InputError(None, None, f"--background must be 3 or 4 numbers, got {self.background!r}")
            object.__setattr__(self, "background", bg)
        if isinstance(self.time, str):
            if self.time != AUTO_TIME:
                raise InputError(None, None, f"--time must be a number, None (default time) or 'auto', "
                                             f"got {self.time!r}")
        elif self.time is not None and (isinstance(self.time, bool) or not isinstance(self.time, (int, float))
                                        or not math.isfinite(self.time)):
            raise InputError(None, None, f"--time must be a finite number, got {self.time!r}")
        if self.time is not None and self.time != AUTO_TIME and self.animate:
            raise InputError(None, None, "--time and --animate exclude each other (--animate plays the stage's "
                                         "whole time range)")
        if self.update_golden and not self.golden:
            raise InputError(None, None, "--update-golden needs --golden DIR")
        if isinstance(self.thresholds, dict):
            object.__setattr__(self, "thresholds", Thresholds(**self.thresholds))
        if not isinstance(self.sheet_tile, int) or self.sheet_tile < 8:
            raise InputError(None, None, f"--sheet-tile must be a whole number >= 8, got {self.sheet_tile!r}")
        if self.sheet_columns is not None and self.sheet_columns < 1:
            raise InputError(None, None, f"--sheet-columns must be >= 1, got {self.sheet_columns}")
        if self.lights not in LIGHT_MODES:
            raise InputError(None, None, f"--lights must be one of {', '.join(LIGHT_MODES)}, got {self.lights!r}")
        w, h = size
        if (self.gif or self.webp) and self.frames * w * h > MAX_ANIMATION_PIXELS:
            raise InputError(None, None, f"--gif/--webp hold every frame in memory: {self.frames} frames of {w}x{h} "
                                         f"are {self.frames * w * h:,} pixels; the limit is "
                                         f"{MAX_ANIMATION_PIXELS:,} (fewer --frames or a smaller --size)")
        if self.sheet:
            k = max(1, math.ceil(max(w, h) / self.sheet_tile))
            cols = self.sheet_columns or max(1, math.ceil(math.sqrt(self.frames)))
            rows = -(-self.frames // cols)
            sw, sh = cols * (w // k) + (cols + 1) * 4, rows * (h // k) + (rows + 1) * 4
            if sw * sh > MAX_SAMPLES or max(sw, sh) > MAX_SIZE:
                raise InputError(None, None, f"--sheet of {self.frames} frames would be {sw}x{sh} pixels; the limit "
                                             f"is {MAX_SIZE} per side and {MAX_SAMPLES:,} pixels (a smaller "
                                             "--sheet-tile, or fewer --frames)")
        # validates the pattern against the frame count before anything renders
        frame_names(self.resolved_pattern, "x", self.frames, self.start_frame)

    @property
    def resolved_pattern(self) -> str:
        return self.pattern if self.pattern is not None else DEFAULT_PATTERN.replace("{ext}", self.fmt)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["size"] = list(self.size)
        if self.background is not None:
            d["background"] = list(self.background)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "TurntableOptions":
        d = dict(d)
        d["size"] = tuple(d["size"])
        if d.get("background") is not None:
            d["background"] = tuple(d["background"])
        d["thresholds"] = Thresholds(**d.get("thresholds", {}))
        return cls(**d)

    def render_dict(self) -> dict:
        """The options that change the pixels of a frame (the resume key's part)."""
        return {k: v for k, v in self.to_dict().items()
                if k in ("frames", "elevation", "start_azimuth", "fit", "padding", "size", "time", "animate",
                         "pattern", "fmt", "start_frame", "fov", "aa", "background", "lights")} | {"pattern": self.resolved_pattern}


_HASHES = re.compile(r"#+")


def frame_names(pattern: str, name: str, frames: int, start_frame: int = 1) -> list[str]:
    """
    The frame file names of a turntable, checked before anything renders.

    Parameters
    ----------
    pattern : str
      A file name (no folder) with ``{name}`` for the asset name and exactly one run of
      ``#`` for the zero-padded frame number, ending in ``.png`` or ``.exr``.
    name : str
      The asset's name.
    frames : int
      Number of frames.
    start_frame : int
      Number of the first frame.

    Returns
    -------
    names : list of str
      ``frames`` distinct file names, in frame order.

    Raises
    ------
    InputError
      When the pattern has no or several ``#`` runs, a folder part, an unknown
      placeholder, an extension other than .png/.exr, or too few ``#`` for the last
      frame number.
    """
    where = "--pattern"
    if not isinstance(pattern, str) or not pattern:
        raise InputError(None, where, "frame pattern must be a file name such as turntable.####.png")
    if "/" in pattern or "\\" in pattern:
        raise InputError(None, where, f"{pattern}: frame pattern must be a file name without a folder "
                                      f"(use -o DIR for the folder)")
    runs = _HASHES.findall(pattern)
    if len(runs) != 1:
        raise InputError(None, where, f"{pattern}: frame pattern needs exactly one run of '#' for the frame "
                                      f"number, e.g. turntable.####.png (found {len(runs)})")
    ext = os.path.splitext(pattern)[1].lower()
    if ext not in FRAME_EXTENSIONS:
        raise InputError(None, where, f"{pattern}: frames must be .png or .exr, got {ext or 'no extension'!r}")
    rest = pattern.replace("{name}", "")
    if "{" in rest or "}" in rest:
        raise InputError(None, where, f"{pattern}: the only placeholder allowed is {{name}}")
    width = len(runs[0])
    last = start_frame + frames - 1
    if len(str(last)) > width:
        need = len(str(last))
        fixed = _HASHES.sub("#" * need, pattern)
        raise InputError(None, where, f"{pattern}: {width} '#' cannot number frame {last} of --frames {frames} "
                                      f"(need {need}: {fixed})")
    head = pattern.replace("{name}", name)
    names = [_HASHES.sub(str(start_frame + i).zfill(width), head, count=1) for i in range(frames)]
    if len(set(names)) != len(names):  # pragma: no cover - guarded by the checks above
        raise InputError(None, where, f"{pattern}: frame names collide")
    return names


# ---------------------------------------------------------------------------------------------
# planning


@dataclass(frozen=True)
class TurntablePlan:
    """
    What a turntable will write, computed before any rendering.

    Attributes
    ----------
    name : str
      Asset name: a file stem, or qualified by folders (``a/model``, see :func:`asset_name`);
      its last part (`stem`) names the files.
    out_dir : str
      Folder of the frames and the other outputs.
    frame_files : tuple of str
      Frame file names (in `out_dir`), frame order.
    frame_numbers : tuple of int
    """

    name: str
    out_dir: str
    frame_files: tuple
    frame_numbers: tuple

    def frame_path(self, i: int) -> Path:
        return Path(self.out_dir) / self.frame_files[i]

    @property
    def stem(self) -> str:
        """The name in file names: the asset name's last part (``a/model`` -> ``model``)."""
        return self.name.rsplit("/", 1)[-1]

    @property
    def record_path(self) -> Path:
        return Path(self.out_dir) / f"{self.stem}{RECORD_SUFFIX}"

    @property
    def camera_path(self) -> Path:
        return Path(self.out_dir) / f"{self.stem}{CAMERA_SUFFIX}"


def check_out_folder(path: PathLike) -> None:
    """
    Check that `path` is, or can be made, a writable folder, before anything renders.

    Raises
    ------
    InputError
      `path` is an existing file (``out: is a file, not a folder``), a part of it is a file,
      or the folder it would be made in is not writable.
    """
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise InputError(p, None, "is a file, not a folder")
    folder = next((a for a in (p, *p.parents) if a.exists()), Path("."))
    if not folder.is_dir():
        raise InputError(p, None, f"cannot make the folder: {folder} is a file, not a folder")
    if not may_access(folder, os.W_OK | os.X_OK):
        raise InputError(p, None, f"cannot write: {folder} is not a writable folder")


def asset_name(stage_path: PathLike) -> str:
    """The name a stage's outputs are written under: its file stem (``chair.usda`` -> ``chair``)."""
    stem = Path(stage_path).name
    for ext in (".usda", ".usdc", ".usdz", ".usd"):
        if stem.lower().endswith(ext):
            return stem[: -len(ext)]
    return Path(stage_path).stem


_NAME_PART = re.compile(r"[A-Za-z0-9._+-]+")


def check_asset_name(name: str, source=None, where=None) -> str:
    """
    `name` if it can name an asset's folder: parts of letters, digits and ``._+-`` joined by ``/``
    (no empty, ``.`` or ``..`` part); else an InputError at `source`, `where`.
    """
    parts = str(name).split("/")
    if not name or any(p in ("", ".", "..") or not _NAME_PART.fullmatch(p) for p in parts):
        raise InputError(source, where, f"asset name {name!r} must be letters, digits and ._+- "
                                        f"(folders joined by '/', no '..')")
    return str(name)


def plan_turntable(stage_path: PathLike, out_dir: PathLike, options: TurntableOptions,
                   name: str | None = None) -> TurntablePlan:
    """Frame names and output folder for `stage_path`; validates the pattern against the frame count."""
    name = name or asset_name(stage_path)
    files = frame_names(options.resolved_pattern, name.rsplit("/", 1)[-1], options.frames, options.start_frame)
    numbers = tuple(options.start_frame + i for i in range(options.frames))
    return TurntablePlan(name=name, out_dir=str(out_dir), frame_files=tuple(files), frame_numbers=numbers)


def camera_sample_times(plan: TurntablePlan, options: TurntableOptions, times: Sequence) -> list:
    """The camera layer's time code of each frame: the frame number, or with ``animate`` the time it shows."""
    return list(times) if options.animate else [float(n) for n in plan.frame_numbers]
