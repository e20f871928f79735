"""
What the rasteriser draws: triangle batches with instance stacks. L1: numpy only.

CONTRACT between the stage extractor (``extract``) and the rasteriser (``raster``).
A batch is one tessellated geometry plus an ``(k, 4, 4)`` stack of world matrices;
instances are never expanded into copied points. All per-vertex attributes index
like ``points``; face-varying data is unwelded by the extractor.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._types import read_only
from .looks import Material, SceneLights, TextureSet


#: The largest frame side, in pixels, the rasteriser draws.
MAX_SIZE = 16384
#: The render outputs beside colour (arbitrary output variables): view depth, normals, prim and instance ids,
#: the unlit base colour and the texture coordinates.
AOVS = ("depth", "normal", "id", "albedo", "st")
#: The largest anti-aliasing factor (``aa x aa`` samples per pixel), the same in every command.
MAX_AA = 16
#: The most samples (width x height x aa^2) one frame may take: 8192x8192 at aa 1, 2048x2048 at aa 4.
MAX_SAMPLES = 1 << 26
#: The most memory one frame may be estimated to need (:func:`frame_bytes`), in bytes.
MAX_FRAME_BYTES = 6 << 30
#: Bytes per sample of the rasteriser's buffers (depth, RGBA, prim id, instance id; + 12 with normals).
SAMPLE_BYTES = 28
#: Bytes per pixel of writing a frame to a file (8-bit copy, sRGB intermediates, the encoded file).
WRITE_BYTES = 64


def frame_bytes(width: int, height: int, aa: int = 1, normals: bool = False) -> int:
    """
    The memory a `width` x `height` frame at `aa` is estimated to need, in bytes: the
    supersampled buffers (:data:`SAMPLE_BYTES` per sample), the resolved frame when ``aa > 1``,
    and writing it (:data:`WRITE_BYTES` per pixel).
    """
    per = SAMPLE_BYTES + (12 if normals else 0)
    pixels = int(width) * int(height)
    return pixels * int(aa) ** 2 * per + pixels * ((per if aa > 1 else 0) + WRITE_BYTES)


def frame_size_problem(width: int, height: int, aa: int = 1, normals: bool = False) -> str | None:
    """
    Why a `width` x `height` frame at `aa` is refused before anything is allocated, or None: more
    than :data:`MAX_SAMPLES` samples, or an estimated :func:`frame_bytes` over :data:`MAX_FRAME_BYTES`.
    """
    samples = int(width) * int(height) * int(aa) ** 2
    if samples > MAX_SAMPLES:
        return (f"{width}x{height} with aa {aa} is {samples:,} samples (width x height x aa^2); the limit is "
                f"{MAX_SAMPLES:,} (e.g. 8192x8192 at aa 1, 2048x2048 at aa 4)")
    need = frame_bytes(width, height, aa, normals)
    if need > MAX_FRAME_BYTES:
        return (f"{width}x{height} with aa {aa}{' and normals' if normals else ''} needs about {need / 1e9:.1f} GB; "
                f"the limit is {MAX_FRAME_BYTES / 1e9:.1f} GB")
    return None


@dataclass(frozen=True)
class MeshBatch:
    """
    One geometry drawn once per instance matrix.

    Attributes
    ----------
    points : (n, 3) float32
      Object-space positions.
    triangles : (m, 3) int32
      Vertex indices, counter-clockwise = front (right-handed) unless `left_handed`.
    normals : (n, 3) float32 or None
      Object-space vertex normals; None = computed by the rasteriser (flat).
    colors : (n, 3) float32 or None
      Linear displayColor per vertex; None = `color`.
    opacity : (n,) float32 or None
      displayOpacity per vertex; None = 1.
    instances : (k, 4, 4) float64
      Column-form object-to-world matrices, one per drawn copy.
    instance_colors : (k, 3) float32 or None
      Per-instance colour overriding `colors` (e.g. inherited from an instance root).
    color : (3,) float
      Fallback colour.
    double_sided : bool
      Draw back faces too.
    left_handed : bool
      Clockwise triangles are front faces.
    prim_id : int
      Index into ``DrawList.prim_paths``; written to the ``id`` AOV.
    instance_ids : (k, 2) int32 or None
      Per instance, the prim id and instance id the ``id`` AOV gets for it, instead of
      `prim_id` and the instance's index (the rasteriser draws copies of one shared
      tessellation as one batch this way, each keeping its own ids).
    name : str
      The prim path, for messages.
    material : looks.Material or None
      The bound UsdPreviewSurface, resolved (None: shaded with the colour fields above).
    varyings : (v, n, 4) float32 or None
      Per-vertex primvars the material reads, slot order ``material.primvars``.
    """

    points: np.ndarray
    triangles: np.ndarray
    instances: np.ndarray
    normals: np.ndarray | None = None
    colors: np.ndarray | None = None
    opacity: np.ndarray | None = None
    instance_colors: np.ndarray | None = None
    color: tuple[float, float, float] = (0.18, 0.18, 0.18)
    double_sided: bool = False
    left_handed: bool = False
    prim_id: int = 0
    name: str = ""
    instance_ids: np.ndarray | None = None
    material: Material | None = None
    varyings: np.ndarray | None = None

    def __post_init__(self):
        pts = np.ascontiguousarray(self.points, dtype=np.float32)
        tri = np.ascontiguousarray(self.triangles, dtype=np.int32)
        inst = np.ascontiguousarray(self.instances, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 3:
            raise ValueError(f"points must be (n, 3), got {pts.shape}")
        if tri.ndim != 2 or tri.shape[1] != 3:
            raise ValueError(f"triangles must be (m, 3), got {tri.shape}")
        if inst.ndim == 2:
            inst = inst[None]
        if inst.ndim != 3 or inst.shape[1:] != (4, 4):
            raise ValueError(f"instances must be (k, 4, 4), got {inst.shape}")
        if tri.size and (tri.min() < 0 or tri.max() >= len(pts)):
            raise ValueError(f"{self.name or 'batch'}: triangle index out of range 0..{len(pts) - 1}")
        object.__setattr__(self, "points", read_only(pts))
        object.__setattr__(self, "triangles", read_only(tri))
        object.__setattr__(self, "instances", read_only(inst))
        n = len(pts)
        for attr, width in (("normals", 3), ("colors", 3), ("opacity", 0)):
            v = getattr(self, attr)
            if v is None:
                continue
            v = np.ascontiguousarray(v, dtype=np.float32)
            want = (n, width) if width else (n,)
            if v.shape != want:
                raise ValueError(f"{attr} must be {want}, got {v.shape}")
            object.__setattr__(self, attr, read_only(v))
        if self.instance_colors is not None:
            ic = np.ascontiguousarray(self.instance_colors, dtype=np.float32)
            if ic.shape != (len(inst), 3):
                raise ValueError(f"instance_colors must be ({len(inst)}, 3), got {ic.shape}")
            object.__setattr__(self, "instance_colors", read_only(ic))
        if self.instance_ids is not None:
            ids = np.ascontiguousarray(self.instance_ids, dtype=np.int32)
            if ids.shape != (len(inst), 2):
                raise ValueError(f"instance_ids must be ({len(inst)}, 2), got {ids.shape}")
            object.__setattr__(self, "instance_ids", read_only(ids))
        if self.material is not None and not isinstance(self.material, Material):
            raise ValueError(f"material must be a looks.Material, got {type(self.material).__name__}")
        if self.varyings is not None:
            v = np.ascontiguousarray(self.varyings, dtype=np.float32)
            if v.ndim != 3 or v.shape[1:] != (n, 4):
                raise ValueError(f"varyings must be (v, {n}, 4), got {v.shape}")
            object.__setattr__(self, "varyings", read_only(v))

    def __getstate__(self):
        # the fields only: what the rasteriser keeps on a batch (``_hierusd_*``) is made again where it is drawn
        return {k: v for k, v in self.__dict__.items() if not k.startswith("_hierusd_")}

    def __setstate__(self, state):
        # a copy from another process (a batch worker's scene): read-only arrays, as `__post_init__`
        # leaves them (pickle does not keep the flag), so the rasteriser's kernels meet the argument
        # types they were compiled and cached for instead of compiling a writable twin of each
        for k, v in state.items():
            if isinstance(v, np.ndarray):
                v.flags.writeable = False
            object.__setattr__(self, k, v)

    @property
    def triangle_count(self) -> int:
        return int(len(self.triangles) * len(self.instances))


@dataclass(frozen=True)
class DrawList:
    """
    Everything to draw for one frame.

    Attributes
    ----------
    batches : tuple of MeshBatch
    prim_paths : tuple of str
      ``prim_paths[b.prim_id]`` is the prim of batch ``b``.
    bounds : (2, 3) float64 or None
      World-space axis-aligned bound (min, max) of what is drawn (from BBoxCache where known).
    up_axis : {"Y", "Z"}
      The stage's up axis, for automatic cameras.
    textures : looks.TextureSet or None
      Every texture the batches' materials read (loaded once for all frames).
    lights : looks.SceneLights or None
      The stage's UsdLux lights (None: it has none).
    """

    batches: tuple = ()
    prim_paths: tuple = ()
    bounds: np.ndarray | None = None
    up_axis: str = "Y"
    textures: TextureSet | None = None
    lights: SceneLights | None = None

    def __getstate__(self):
        # the fields only: what the rasteriser keeps on a DrawList (``_hierusd_*``) is made again where it is drawn
        return {k: v for k, v in self.__dict__.items() if not k.startswith("_hierusd_")}

    def __setstate__(self, state):
        for k, v in state.items():
            object.__setattr__(self, k, v)

    def __post_init__(self):
        object.__setattr__(self, "batches", tuple(self.batches))
        object.__setattr__(self, "prim_paths", tuple(self.prim_paths))
        if self.bounds is not None:
            b = np.array(self.bounds, dtype=np.float64)
            if b.shape != (2, 3):
                raise ValueError(f"bounds must be (2, 3), got {b.shape}")
            object.__setattr__(self, "bounds", read_only(b))

    @property
    def triangle_count(self) -> int:
        return sum(b.triangle_count for b in self.batches)

    def computed_bounds(self) -> np.ndarray | None:
        """World bound from the points and instance matrices (when `bounds` is not given)."""
        lo = np.full(3, np.inf)
        hi = np.full(3, -np.inf)
        for b in self.batches:
            if not len(b.points):
                continue
            pmin, pmax = b.points.min(0).astype(np.float64), b.points.max(0).astype(np.float64)
            corners = np.array([[x, y, z, 1.0] for x in (pmin[0], pmax[0]) for y in (pmin[1], pmax[1])
                                for z in (pmin[2], pmax[2])])
            for i0 in range(0, len(b.instances), 65536):  # chunked: huge instance stacks stay cheap
                w = np.einsum("kij,cj->kci", b.instances[i0:i0 + 65536], corners)[..., :3].reshape(-1, 3)
                lo = np.minimum(lo, w.min(0))
                hi = np.maximum(hi, w.max(0))
        if not np.all(np.isfinite(lo)):
            return None
        return np.stack([lo, hi])
