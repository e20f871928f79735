"""
What surfaces are shaded with, as plain numpy: materials, textures, lights. L1: numpy only.

CONTRACT between the stage side (:mod:`hierusd.materials`, :mod:`hierusd.lights`, which read
UsdShade and UsdLux) and the rasteriser (:mod:`hierusd.raster`), which never imports pxr:

- a :class:`Material` is one UsdPreviewSurface with its inputs resolved to a table, one row per
  input: a constant, a primvar (a per-vertex slot of ``MeshBatch.varyings``) or a texture lookup
  (texture slot, the st it reads, the UsdTransform2d affine, scale, bias, wrap modes);
- a :class:`TextureSet` holds every texture of a scene once, as linear half-float mip pyramids
  in one flat array (row 0 of a level is its bottom row: st (0, 0) is the bottom-left corner);
- :class:`SceneLights` holds the stage's UsdLux lights as rows of numbers in world space, and
  the dome light as an :class:`Environment` (irradiance as spherical harmonics, radiance
  pre-filtered for a few roughnesses).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .._types import read_only

class _ReadOnlyPickle:
    """Arrays come out of pickle read-only, as they went in (a batch worker's kernels then meet the argument
    types they were compiled for, not a writable twin of each)."""

    def __setstate__(self, state):
        for k, v in state.items():
            if isinstance(v, np.ndarray):
                v.flags.writeable = False
            object.__setattr__(self, k, v)


# --------------------------------------------------------------------------- material table

#: UsdPreviewSurface inputs, in table-row order.
INPUTS = ("diffuseColor", "emissiveColor", "specularColor", "metallic", "roughness", "clearcoat",
          "clearcoatRoughness", "opacity", "opacityThreshold", "ior", "occlusion", "normal",
          "useSpecularWorkflow")
#: The specification's defaults (openusd.org, "UsdPreviewSurface Specification").
DEFAULTS = {"diffuseColor": (0.18, 0.18, 0.18), "emissiveColor": (0.0, 0.0, 0.0), "specularColor": (0.0, 0.0, 0.0),
            "metallic": 0.0, "roughness": 0.5, "clearcoat": 0.0, "clearcoatRoughness": 0.01, "opacity": 1.0,
            "opacityThreshold": 0.0, "ior": 1.5, "occlusion": 1.0, "normal": (0.0, 0.0, 1.0),
            "useSpecularWorkflow": 0.0}
#: Channels of each input (3 = a colour or vector).
WIDTHS = {name: (3 if isinstance(v, tuple) else 1) for name, v in DEFAULTS.items()}
(I_DIFFUSE, I_EMISSIVE, I_SPECULAR, I_METALLIC, I_ROUGHNESS, I_CLEARCOAT, I_CLEARCOAT_ROUGHNESS, I_OPACITY,
 I_OPACITY_THRESHOLD, I_IOR, I_OCCLUSION, I_NORMAL, I_USE_SPECULAR) = range(len(INPUTS))

K_CONST, K_PRIMVAR, K_TEXTURE = 0, 1, 2
C_KIND = 0
C_VALUE = 1  # 4 columns
C_SLOT = 5
C_CHAN = 6
C_WIDTH = 7
C_TEX = 8
C_XF = 9  # 6 columns: s' = a s + b t + c, t' = d s + e t + f
C_SCALE = 15  # 4
C_BIAS = 19  # 4
C_WRAP_S = 23
C_WRAP_T = 24
C_ST = 25  # 2: the st of a texture whose st is not connected
C_FALLBACK = 27  # 4
MAT_COLS = 31

WRAP_BLACK, WRAP_CLAMP, WRAP_REPEAT, WRAP_MIRROR = 0, 1, 2, 3
WRAPS = {"black": WRAP_BLACK, "clamp": WRAP_CLAMP, "repeat": WRAP_REPEAT, "mirror": WRAP_MIRROR}
#: UsdUVTexture outputs -> (first channel, channel count)
OUTPUTS = {"r": (0, 1), "g": (1, 1), "b": (2, 1), "a": (3, 1), "rgb": (0, 3), "rgba": (0, 4)}

IDENTITY_XF = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0)


def constant_row(value) -> np.ndarray:
    """A table row holding a constant (a scalar fills channel 0; a colour channels 0-2)."""
    row = np.zeros(MAT_COLS)
    v = np.atleast_1d(np.asarray(value, dtype=np.float64)).ravel()[:4]
    row[C_KIND] = K_CONST
    row[C_VALUE:C_VALUE + v.size] = v
    if v.size == 1:
        row[C_VALUE + 1:C_VALUE + 3] = v[0]  # a scalar read as a colour is grey
    row[C_WIDTH] = v.size
    row[C_XF:C_XF + 6] = IDENTITY_XF
    row[C_SCALE:C_SCALE + 4] = 1.0
    return row


def default_table() -> np.ndarray:
    """The table of a UsdPreviewSurface with every input at its default."""
    return np.stack([constant_row(DEFAULTS[name]) for name in INPUTS])


@dataclass(frozen=True)
class Material(_ReadOnlyPickle):
    """
    One UsdPreviewSurface, resolved.

    Attributes
    ----------
    table : (len(INPUTS), MAT_COLS) float64
      Read-only; one row per input in `INPUTS` order (columns ``C_*``, kinds ``K_*``).
    primvars : tuple of str
      The primvar read into each slot of ``MeshBatch.varyings`` (slot 0 is the ``st`` AOV's).
    name : str
      The material's prim path, for messages.
    st_slot : int
      The varying slot the ``st`` AOV shows, -1 for none.
    """

    table: np.ndarray
    primvars: tuple = ()
    name: str = ""
    st_slot: int = -1

    def __post_init__(self):
        t = np.array(self.table, dtype=np.float64)
        if t.shape != (len(INPUTS), MAT_COLS):
            raise ValueError(f"table must be ({len(INPUTS)}, {MAT_COLS}), got {t.shape}")
        if not np.all(np.isfinite(t)):
            raise ValueError(f"{self.name or 'material'}: table values must be finite")
        object.__setattr__(self, "table", read_only(t))
        object.__setattr__(self, "primvars", tuple(str(p) for p in self.primvars))

    @property
    def textured(self) -> bool:
        return bool(np.any(self.table[:, C_KIND] == K_TEXTURE))

    @property
    def constant(self) -> bool:
        return bool(np.all(self.table[:, C_KIND] == K_CONST))

    def value(self, name: str) -> np.ndarray:
        """The constant of input `name` (its first WIDTHS[name] channels); ValueError if not constant."""
        row = self.table[INPUTS.index(name)]
        if row[C_KIND] != K_CONST:
            raise ValueError(f"{self.name}: {name} is not a constant")
        return row[C_VALUE:C_VALUE + WIDTHS[name]].copy()

    @property
    def cutout(self) -> bool:
        """opacityThreshold > 0: opacity below it is a hole, above it opaque."""
        row = self.table[I_OPACITY_THRESHOLD]
        return row[C_KIND] != K_CONST or row[C_VALUE] > 0.0

    def key(self) -> bytes:
        """Equal for materials that shade alike (same table, same primvar slots)."""
        return self.table.tobytes() + "\0".join(self.primvars).encode() + bytes([self.st_slot + 1])


# --------------------------------------------------------------------------- textures

MAX_LEVELS = 16
UDIM_TILES = 100  # 1001 .. 1100: ten tiles across, ten up
DEFAULT_TEXTURE_BUDGET = 1 << 30


def _box_down(a: np.ndarray, axis: int, n_out: int) -> np.ndarray:
    """Box-filter `a` along `axis` to `n_out` samples: each output averages the input span it covers
    (exact area weights through the running sum, so odd sizes are filtered too)."""
    n = a.shape[axis]
    if n_out == n:
        return a
    if n == 2 * n_out:
        a0 = np.take(a, np.arange(0, n, 2), axis=axis)
        a1 = np.take(a, np.arange(1, n, 2), axis=axis)
        return (a0 + a1) * 0.5
    shape = list(a.shape)
    shape[axis] = 1
    s = np.concatenate([np.zeros(shape), np.cumsum(a, axis=axis, dtype=np.float64)], axis=axis)
    edges = np.arange(n_out + 1) * (n / n_out)
    lo = np.floor(edges).astype(np.int64).clip(0, n)
    frac = edges - lo
    hi = np.minimum(lo + 1, n)
    s_lo = np.take(s, lo, axis=axis)
    s_hi = np.take(s, hi, axis=axis)
    bshape = [1] * a.ndim
    bshape[axis] = n_out + 1
    at = s_lo + (s_hi - s_lo) * frac.reshape(bshape)
    d = np.diff(at, axis=axis)
    return d / (n / n_out)


def mip_pyramid(image: np.ndarray, max_levels: int = MAX_LEVELS) -> list:
    """
    Box-filtered mip levels of a linear image, down to 1 x 1.

    Parameters
    ----------
    image : (h, w, c) float
      Linear values; row 0 is the image's bottom row (t = 0).

    Returns
    -------
    levels : list of (h_k, w_k, c) float32
      Level k has ``max(1, h >> k) x max(1, w >> k)`` texels.
    """
    a = np.asarray(image, dtype=np.float64)
    if a.ndim != 3 or a.shape[2] not in (1, 2, 3, 4) or min(a.shape[:2]) < 1:
        raise ValueError(f"image must be (h, w, 1..4), got {a.shape}")
    out = [a.astype(np.float32)]
    while len(out) < max_levels and (a.shape[0] > 1 or a.shape[1] > 1):
        h, w = max(1, a.shape[0] // 2), max(1, a.shape[1] // 2)
        a = _box_down(_box_down(a, 0, h), 1, w)
        out.append(a.astype(np.float32))
    return out


_HALF_MAX = 65504.0


def to_half_bits(a: np.ndarray) -> np.ndarray:
    """float -> IEEE half bits (uint16), finite values clamped to +-65504, NaN -> 0."""
    a = np.nan_to_num(np.asarray(a, dtype=np.float32), nan=0.0, posinf=_HALF_MAX, neginf=-_HALF_MAX)
    return np.clip(a, -_HALF_MAX, _HALF_MAX).astype(np.float16).view(np.uint16)


def half_table() -> np.ndarray:
    """(65536,) float32: the value of every half-float bit pattern (how the rasteriser decodes texels)."""
    return np.arange(65536, dtype=np.uint32).astype(np.uint16).view(np.float16).astype(np.float32)


@dataclass(frozen=True)
class TextureSet(_ReadOnlyPickle):
    """
    Every texture of a scene, once: linear half-float mip pyramids in one flat array.

    Attributes
    ----------
    texels : (N,) uint16
      Half-float bits. Texture t level k starts at ``levels[t, k, 0]``: ``height x width x channels``
      values, row-major, row 0 = the bottom row (t = 0), channels interleaved.
    levels : (T, MAX_LEVELS, 4) int64
      Per texture and level: offset, width, height, channels (width 0 past the last level).
    nlevels : (T,) int64
    slots : (S, 1 + UDIM_TILES) int64
      Per material texture slot: ``[udim, tile_1001, ..., tile_1100]``; a plain texture is
      ``[0, t, -1, ...]``; -1 where a UDIM tile has no file (the node's fallback shows).
    names : tuple of str
      The file of each texture, for messages.
    full_sizes : tuple of (int, int)
      Each texture's (width, height) as read, before `budget` halved it.
    """

    texels: np.ndarray
    levels: np.ndarray
    nlevels: np.ndarray
    slots: np.ndarray
    names: tuple = ()
    full_sizes: tuple = ()

    def __post_init__(self):
        for name, dtype in (("texels", np.uint16), ("levels", np.int64), ("nlevels", np.int64), ("slots", np.int64)):
            object.__setattr__(self, name, read_only(np.ascontiguousarray(getattr(self, name), dtype=dtype)))
        if self.levels.ndim != 3 or self.levels.shape[1:] != (MAX_LEVELS, 4):
            raise ValueError(f"levels must be (T, {MAX_LEVELS}, 4), got {self.levels.shape}")
        if self.slots.ndim != 2 or self.slots.shape[1] != 1 + UDIM_TILES:
            raise ValueError(f"slots must be (S, {1 + UDIM_TILES}), got {self.slots.shape}")

    @property
    def nbytes(self) -> int:
        return int(self.texels.nbytes)

    @staticmethod
    def build(images, slots, budget: int = DEFAULT_TEXTURE_BUDGET) -> "TextureSet":
        """
        Pyramids of `images` in one array, halved until they fit `budget` bytes.

        Parameters
        ----------
        images : sequence of (name, (h, w, c) float array)
          Linear values, row 0 = the TOP row of the file (flipped here so that t = 0 is the bottom).
        slots : sequence of sequence of int
          Per slot: the texture index of each UDIM tile (a plain texture: one entry), -1 for none;
          a slot of more than one entry is a UDIM slot.
        budget : int
          Bytes for all pyramids together; level 0 of the largest texture is dropped (its next
          level kept) until they fit, while a texture has more than one level.
        """
        pyramids = [mip_pyramid(np.asarray(img)[::-1]) for _name, img in images]
        full = tuple((int(np.asarray(img).shape[1]), int(np.asarray(img).shape[0])) for _name, img in images)

        def size(p):
            return sum(lv.size for lv in p) * 2

        total = sum(size(p) for p in pyramids)
        while total > budget:
            order = sorted((i for i, p in enumerate(pyramids) if len(p) > 1), key=lambda i: -pyramids[i][0].size)
            if not order:
                break
            i = order[0]
            total -= pyramids[i][0].size * 2
            pyramids[i] = pyramids[i][1:]
        levels = np.zeros((len(pyramids), MAX_LEVELS, 4), np.int64)
        nlevels = np.zeros(len(pyramids), np.int64)
        chunks, offset = [], 0
        for t, p in enumerate(pyramids):
            nlevels[t] = len(p)
            for k, lv in enumerate(p):
                levels[t, k] = (offset, lv.shape[1], lv.shape[0], lv.shape[2])
                chunks.append(to_half_bits(lv).ravel())
                offset += lv.size
        texels = np.concatenate(chunks) if chunks else np.zeros(0, np.uint16)
        table = np.full((len(slots), 1 + UDIM_TILES), -1, np.int64)
        for s, tiles in enumerate(slots):
            tiles = list(tiles)
            table[s, 0] = 1 if len(tiles) > 1 else 0
            table[s, 1:1 + len(tiles)] = tiles
        return TextureSet(texels=texels, levels=levels, nlevels=nlevels, slots=table,
                          names=tuple(n for n, _img in images), full_sizes=full)


def pyramid_bytes(width: int, height: int, channels: int) -> int:
    """Bytes a texture of this size takes in a TextureSet (half floats, all levels)."""
    total, w, h = 0, width, height
    while True:
        total += w * h * channels * 2
        if w == 1 and h == 1:
            return total
        w, h = max(1, w // 2), max(1, h // 2)


# --------------------------------------------------------------------------- lights

#: How a stage is lit (``--lights``; :mod:`hierusd.raster.lighting` draws each).
LIGHTING_MODES = ("auto", "stage", "camera", "studio", "none")

L_DISTANT, L_SPHERE, L_DISK, L_RECT = 0, 1, 2, 3
LIGHT_KINDS = {"DistantLight": L_DISTANT, "SphereLight": L_SPHERE, "DiskLight": L_DISK, "RectLight": L_RECT}
C_LKIND = 0
C_LPOS = 1  # 3
C_LDIR = 4  # 3
C_LCOLOR = 7  # 3
C_LDIFFUSE = 10
C_LSPECULAR = 11
C_LFALLOFF = 12
LIGHT_COLS = 13

SH_BANDS = 9
PREFILTER_ROUGHNESS = (0.0, 0.2, 0.4, 0.6, 0.8, 1.0)


def light_row(kind: int, position, direction, color, *, diffuse: float = 1.0, specular: float = 1.0,
              falloff: int = 2) -> np.ndarray:
    """One row of ``SceneLights.lights`` (see the module docstring of :mod:`hierusd.looks`)."""
    row = np.zeros(LIGHT_COLS)
    row[C_LKIND] = kind
    row[C_LPOS:C_LPOS + 3] = position
    d = np.asarray(direction, dtype=np.float64)
    n = np.linalg.norm(d)
    row[C_LDIR:C_LDIR + 3] = d / n if n > 0 else (0.0, 0.0, -1.0)
    row[C_LCOLOR:C_LCOLOR + 3] = color
    row[C_LDIFFUSE] = diffuse
    row[C_LSPECULAR] = specular
    row[C_LFALLOFF] = falloff
    return row


def _sh_basis(x, y, z) -> np.ndarray:
    """Real spherical harmonics Y_lm of bands 0-2 at unit directions, (..., 9)."""
    return np.stack([np.full_like(x, 0.282095), 0.488603 * y, 0.488603 * z, 0.488603 * x,
                     1.092548 * x * y, 1.092548 * y * z, 0.315392 * (3.0 * z * z - 1.0),
                     1.092548 * x * z, 0.546274 * (x * x - y * y)], axis=-1)


#: Convolution of the SH bands with the clamped cosine, divided by pi (Ramamoorthi & Hanrahan 2001).
SH_COSINE = np.array([1.0, 2.0 / 3.0, 2.0 / 3.0, 2.0 / 3.0, 0.25, 0.25, 0.25, 0.25, 0.25])


def latlong_directions(width: int, height: int):
    """
    Unit directions (dome frame) of the texel centres of a ``width x height`` lat-long image
    (OpenEXR's convention, as UsdLux's DomeLight: row 0 top = +Y, column 0 = longitude +pi, longitude 0 = +Z,
    longitude +pi/2 = +X), and each texel's solid angle.

    Returns
    -------
    dirs : (height, width, 3) float64
    solid_angle : (height, 1) float64
    """
    lat = math.pi / 2 - (np.arange(height) + 0.5) * math.pi / height
    lon = math.pi - (np.arange(width) + 0.5) * 2 * math.pi / width
    cl = np.cos(lat)[:, None]
    dirs = np.stack([cl * np.sin(lon)[None, :], np.broadcast_to(np.sin(lat)[:, None], (height, width)),
                     cl * np.cos(lon)[None, :]], axis=-1)
    edges = math.pi / 2 - np.arange(height + 1) * math.pi / height
    omega = (np.sin(edges[:-1]) - np.sin(edges[1:])) * (2 * math.pi / width)
    return dirs, omega[:, None]


def _ggx_prefilter(img: np.ndarray, dirs: np.ndarray, omega: np.ndarray, roughness: float, out_w: int,
                   out_h: int) -> np.ndarray:
    """Radiance around each output direction r weighted by the GGX lobe D(h)(n.l) with n = v = r."""
    odirs, _ = latlong_directions(out_w, out_h)
    src = dirs.reshape(-1, 3)
    w_src = np.broadcast_to(omega, img.shape[:2]).reshape(-1)
    rad = img.reshape(-1, 3)
    alpha = max(roughness * roughness, 1e-4)
    a2 = alpha * alpha
    out = np.empty((out_h * out_w, 3))
    od = odirs.reshape(-1, 3)
    for i0 in range(0, len(od), 256):
        r = od[i0:i0 + 256]
        cos = r @ src.T  # n . l with n = r
        nl = np.clip(cos, 0.0, None)
        # h between v = r and l: n.h = sqrt((1 + r.l) / 2)
        nh2 = np.clip((1.0 + cos) * 0.5, 0.0, 1.0)
        d = a2 / (math.pi * (nh2 * (a2 - 1.0) + 1.0) ** 2)
        w = d * nl * w_src[None, :]
        s = w.sum(axis=1)
        out[i0:i0 + 256] = (w @ rad) / np.where(s > 0, s, 1.0)[:, None]
    return out.reshape(out_h, out_w, 3)


@dataclass(frozen=True)
class Environment(_ReadOnlyPickle):
    """
    A dome light: diffuse irradiance and pre-filtered specular radiance.

    Attributes
    ----------
    sh : (9, 3) float64
      Irradiance / pi as band 0-2 real spherical harmonics of the dome-frame normal (``albedo *
      sum_k sh[k] Y_k(n)`` is the diffuse light: a constant dome of radiance L gives L exactly).
    prefiltered : (R, h, w, 3) float32
      Lat-long radiance (row 0 = +Y) pre-filtered with the GGX lobe of roughness
      ``PREFILTER_ROUGHNESS[k]``.
    to_dome : (3, 3) float64
      World -> dome frame rotation.
    diffuse, specular : float
      The light's multipliers.
    name : str
    """

    sh: np.ndarray
    prefiltered: np.ndarray
    to_dome: np.ndarray = field(default_factory=lambda: np.eye(3))
    diffuse: float = 1.0
    specular: float = 1.0
    name: str = ""

    def __post_init__(self):
        sh = np.array(self.sh, dtype=np.float64)
        pf = np.ascontiguousarray(self.prefiltered, dtype=np.float32)
        rot = np.array(self.to_dome, dtype=np.float64)
        if sh.shape != (SH_BANDS, 3):
            raise ValueError(f"sh must be (9, 3), got {sh.shape}")
        if pf.ndim != 4 or pf.shape[0] != len(PREFILTER_ROUGHNESS) or pf.shape[3] != 3:
            raise ValueError(f"prefiltered must be ({len(PREFILTER_ROUGHNESS)}, h, w, 3), got {pf.shape}")
        if rot.shape != (3, 3):
            raise ValueError(f"to_dome must be (3, 3), got {rot.shape}")
        object.__setattr__(self, "sh", read_only(sh))
        object.__setattr__(self, "prefiltered", read_only(pf))
        object.__setattr__(self, "to_dome", read_only(rot))

    @staticmethod
    def constant(radiance, **kw) -> "Environment":
        """A dome of one radiance (linear RGB) in every direction."""
        c = np.asarray(radiance, dtype=np.float64).reshape(3)
        sh = np.zeros((SH_BANDS, 3))
        sh[0] = c / 0.282095  # so that sh[0] * Y_00 = c
        pf = np.broadcast_to(c.astype(np.float32), (len(PREFILTER_ROUGHNESS), 1, 1, 3))
        return Environment(sh=sh, prefiltered=pf, **kw)

    @staticmethod
    def from_latlong(image, *, scale=(1.0, 1.0, 1.0), prefilter_size: int = 64, **kw) -> "Environment":
        """
        From a lat-long radiance image (linear, row 0 = the top, +Y), times `scale`.

        The irradiance is the image's band 0-2 spherical harmonics convolved with the cosine
        lobe (exact for a dome whose radiance has no detail above band 2, such as a sky brighter
        at the top than at the bottom; a few percent off for sharp small lights); the specular
        levels are the image box-filtered to ``prefilter_size x prefilter_size / 2`` texels, then
        (above roughness 0) convolved with the GGX lobe of each roughness.
        """
        img = np.asarray(image, dtype=np.float64)
        if img.ndim != 3 or img.shape[2] < 3:
            raise ValueError(f"a dome image must be (h, w, 3+), got {img.shape}")
        img = img[..., :3] * np.asarray(scale, dtype=np.float64).reshape(1, 1, 3)
        h, w = img.shape[:2]
        dirs, omega = latlong_directions(w, h)
        # the dome frame: x, y, z as in `latlong_directions`; SH basis over (x, y, z)
        basis = _sh_basis(dirs[..., 0], dirs[..., 1], dirs[..., 2])  # (h, w, 9)
        coeff = np.einsum("hwk,hwc,h->kc", basis, img, omega[:, 0])
        sh = coeff * SH_COSINE[:, None]
        pw = int(max(2, prefilter_size))
        mid = _box_down(_box_down(img, 0, max(1, pw // 2)), 1, pw)
        mdirs, momega = latlong_directions(mid.shape[1], mid.shape[0])
        pf = np.empty((len(PREFILTER_ROUGHNESS),) + mid.shape, np.float32)
        pf[0] = mid
        for k, r in enumerate(PREFILTER_ROUGHNESS[1:], 1):
            pf[k] = _ggx_prefilter(mid, mdirs, momega, r, mid.shape[1], mid.shape[0])
        return Environment(sh=sh, prefiltered=pf, **kw)


def brdf_lut(size: int = 32, samples: int = 256) -> np.ndarray:
    """
    The split-sum table of the GGX specular lobe (Smith-Schlick G with k = alpha / 2, as Storm's
    preview surface): ``lut[i, j] = (A, B)`` for n.v = (i + 0.5) / size and roughness
    = (j + 0.5) / size, so that the pre-filtered radiance times ``F0 A + B`` is the lobe's
    reflection (F90 = 1). Deterministic quadrature (a fixed Hammersley set).

    Returns
    -------
    lut : (size, size, 2) float64
    """
    nv = (np.arange(size) + 0.5) / size
    rough = (np.arange(size) + 0.5) / size
    i = np.arange(samples)
    u = (i + 0.5) / samples
    rev = np.array([int(f"{k:016b}"[::-1], 2) for k in i], dtype=np.float64) / 65536.0  # radical inverse
    out = np.zeros((size, size, 2))
    for a_i, nvi in enumerate(nv):
        v = np.array([math.sqrt(1 - nvi * nvi), 0.0, nvi])
        for r_j, r in enumerate(rough):
            alpha = r * r
            phi = 2 * math.pi * u
            cos_t = np.sqrt((1 - rev) / (1 + (alpha * alpha - 1) * rev))
            sin_t = np.sqrt(1 - cos_t * cos_t)
            hvec = np.stack([sin_t * np.cos(phi), sin_t * np.sin(phi), cos_t], axis=1)
            vh = hvec @ v
            lvec = 2 * vh[:, None] * hvec - v
            nl = np.clip(lvec[:, 2], 0, None)
            nh = np.clip(hvec[:, 2], 0, None)
            vh = np.clip(vh, 0, None)
            k = alpha * 0.5
            g = (nvi / (nvi * (1 - k) + k)) * (nl / (nl * (1 - k) + k))
            gvis = np.where(nl > 0, g * vh / (nh * nvi + 1e-12), 0.0)
            fc = (1 - vh) ** 5
            out[a_i, r_j, 0] = np.mean((1 - fc) * gvis)
            out[a_i, r_j, 1] = np.mean(fc * gvis)
    return out


@dataclass(frozen=True)
class SceneLights(_ReadOnlyPickle):
    """
    The stage's lights, in world space.

    Attributes
    ----------
    lights : (NL, LIGHT_COLS) float64
      One row per DistantLight / SphereLight / DiskLight / RectLight (columns ``C_L*``).
    dome : Environment or None
    names : tuple of str
      The prim path of each row (then of the dome).
    """

    lights: np.ndarray = field(default_factory=lambda: np.zeros((0, LIGHT_COLS)))
    dome: Environment | None = None
    names: tuple = ()

    def __post_init__(self):
        a = np.array(self.lights, dtype=np.float64).reshape(-1, LIGHT_COLS)
        if not np.all(np.isfinite(a)):
            raise ValueError("light values must be finite")
        object.__setattr__(self, "lights", read_only(a))
        object.__setattr__(self, "names", tuple(self.names))

    def __len__(self) -> int:
        return len(self.lights) + (self.dome is not None)
