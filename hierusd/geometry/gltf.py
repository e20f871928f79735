"""
glTF 2.0 files (``.gltf`` with its buffers, or binary ``.glb``) read into plain arrays. L1: numpy and
the standard library only; no pxr.

Only the container is read here: the JSON document, its buffers, and accessors decoded to numpy
(strides, normalised integers and sparse accessors as the glTF 2.0 specification defines them,
https://registry.khronos.org/glTF/specs/2.0/glTF-2.0.html). :mod:`hierusd.geometry.meshscene` turns the
document into nodes, meshes and materials.

Why not trimesh's glTF loader (trimesh reads every other mesh format here): it reads texture
coordinates and materials only when Pillow is installed, stores the base colour factor as 8-bit
RGBA, decodes images (so an image's own bytes and file name are gone), drops samplers and
texCoord sets, and does not say which glTF mesh primitive each of its geometries came from, which
the materials and instancing need. The tests hold this reader against trimesh's scene graph.
"""
from __future__ import annotations

import base64
import json
import struct
import urllib.parse
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._inputs import read_input_bytes
from .._types import PathLike
from ..errors import InputError

__all__ = ["GltfDocument", "read_gltf"]

_COMPONENTS = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}
_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
_NORM = {5120: 127.0, 5121: 255.0, 5122: 32767.0, 5123: 65535.0}
_GLB_MAGIC = b"glTF"
_JSON_CHUNK, _BIN_CHUNK = 0x4E4F534A, 0x004E4942


@dataclass(frozen=True, eq=False)
class GltfDocument:
    """
    A glTF document: its JSON (``doc``), its buffers, and where it came from.

    Attributes
    ----------
    doc : dict
      The parsed JSON.
    buffers : list of bytes
      Every buffer's bytes (the GLB's BIN chunk for a buffer without a uri).
    source : str
      The file, for messages and for resolving relative image URIs.
    """

    doc: dict
    buffers: list
    source: str

    @property
    def folder(self) -> Path:
        return Path(self.source).resolve().parent

    def err(self, where: str, message: str) -> InputError:
        return InputError(self.source, where, message)

    def view_bytes(self, index: int) -> bytes:
        """The bytes of buffer view `index`."""
        try:
            bv = self.doc["bufferViews"][index]
            buf = self.buffers[bv["buffer"]]
            start = int(bv.get("byteOffset", 0))
            end = start + int(bv["byteLength"])
        except (KeyError, IndexError, TypeError, ValueError):
            raise self.err(f"bufferViews[{index}]", "missing or malformed buffer view") from None
        if end > len(buf):
            raise self.err(f"bufferViews[{index}]", f"runs past the end of buffer {bv['buffer']} "
                                                    f"({end} > {len(buf)} bytes)")
        return buf[start:end]

    def accessor(self, index: int) -> np.ndarray:
        """
        Accessor `index` as a float64 ``(count, width)`` array (integers stay integer unless
        normalised; normalised ones become floats in [0, 1] or [-1, 1] per the specification).
        """
        where = f"accessors[{index}]"
        try:
            acc = self.doc["accessors"][index]
            ctype, typ, count = int(acc["componentType"]), acc["type"], int(acc["count"])
            dtype, width = np.dtype(_COMPONENTS[ctype]).newbyteorder("<"), _WIDTH[typ]
        except (KeyError, IndexError, TypeError, ValueError):
            raise self.err(where, "missing or malformed accessor") from None
        if "bufferView" in acc:
            data = self.view_bytes(int(acc["bufferView"]))
            bv = self.doc["bufferViews"][int(acc["bufferView"])]
            offset = int(acc.get("byteOffset", 0))
            size = dtype.itemsize * width
            stride = int(bv.get("byteStride", 0)) or size
            need = offset + stride * (count - 1) + size if count else 0
            if need > len(data):
                raise self.err(where, f"needs {need} bytes, its buffer view has {len(data)}")
            out = np.ndarray((count, width), dtype=dtype, buffer=data, offset=offset,
                             strides=(stride, dtype.itemsize)).copy()
        else:
            out = np.zeros((count, width), dtype=dtype)
        sp = acc.get("sparse")
        if sp:
            n = int(sp["count"])
            it = np.dtype(_COMPONENTS[int(sp["indices"]["componentType"])]).newbyteorder("<")
            ib = self.view_bytes(int(sp["indices"]["bufferView"]))
            idx = np.frombuffer(ib, dtype=it, count=n, offset=int(sp["indices"].get("byteOffset", 0)))
            vb = self.view_bytes(int(sp["values"]["bufferView"]))
            vals = np.frombuffer(vb, dtype=dtype, count=n * width,
                                 offset=int(sp["values"].get("byteOffset", 0))).reshape(n, width)
            if n and int(idx.max()) >= count:
                raise self.err(where, "sparse index out of range")
            out[idx.astype(np.int64)] = vals
        if acc.get("normalized") and ctype in _NORM:
            return np.maximum(out.astype(np.float64) / _NORM[ctype], -1.0)
        return out.astype(np.float64) if ctype == 5126 else out

    def image_bytes(self, index: int) -> tuple[bytes | None, str | None, str]:
        """
        (bytes, file, extension) of image `index`: embedded images give their bytes and no file;
        an image in a file of its own gives (None, path, extension).
        """
        img = self.doc["images"][index]
        mime = img.get("mimeType", "")
        ext = {"image/png": ".png", "image/jpeg": ".jpg", "image/webp": ".webp", "image/ktx2": ".ktx2"}.get(mime, "")
        if "bufferView" in img:
            return self.view_bytes(int(img["bufferView"])), None, ext or ".png"
        uri = img.get("uri", "")
        if uri.startswith("data:"):
            head, _, payload = uri.partition(",")
            if not ext:
                ext = {"image/png": ".png", "image/jpeg": ".jpg"}.get(head[5:].split(";")[0], ".png")
            return base64.b64decode(payload), None, ext
        path = self.folder / urllib.parse.unquote(uri)
        return None, str(path), path.suffix.lower()


def _load_uri(uri: str, folder: Path, source: str, where: str) -> bytes:
    if uri.startswith("data:"):
        head, _, payload = uri.partition(",")
        if ";base64" not in head:
            return urllib.parse.unquote_to_bytes(payload)
        return base64.b64decode(payload)
    path = folder / urllib.parse.unquote(uri)
    try:
        return path.read_bytes()
    except OSError as exc:
        raise InputError(source, where, f"cannot read {uri!r} ({path}): {exc.strerror or exc}") from None


def read_gltf(path: PathLike) -> GltfDocument:
    """
    Read a ``.gltf`` (JSON, its ``.bin`` buffers beside it or as data URIs) or a ``.glb``.

    Raises
    ------
    InputError
      Not glTF 2.0, truncated, bad JSON, or a buffer that cannot be read.
    """
    source = str(path)
    data = read_input_bytes(path, "glTF")
    bin_chunk = None
    if data[:4] == _GLB_MAGIC:
        if len(data) < 20:
            raise InputError(source, None, "truncated GLB header")
        _, version, length = struct.unpack_from("<4sII", data, 0)
        if version != 2:
            raise InputError(source, None, f"GLB version {version}; only glTF 2.0 is read")
        pos, chunks = 12, []
        while pos + 8 <= min(length, len(data)):
            clen, ctype = struct.unpack_from("<II", data, pos)
            chunks.append((ctype, data[pos + 8:pos + 8 + clen]))
            pos += 8 + clen
        if not chunks or chunks[0][0] != _JSON_CHUNK:
            raise InputError(source, None, "GLB without a JSON chunk")
        text = chunks[0][1]
        bin_chunk = next((c for t, c in chunks[1:] if t == _BIN_CHUNK), None)
    else:
        text = data
    try:
        doc = json.loads(text.decode("utf-8-sig") if isinstance(text, bytes) else text)
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(source, None, f"not glTF: {exc}") from None
    if not isinstance(doc, dict) or not str(doc.get("asset", {}).get("version", "")).startswith("2"):
        raise InputError(source, None, "not a glTF 2.0 document (asset.version must be 2.x)")
    folder = Path(source).resolve().parent
    buffers = []
    for i, b in enumerate(doc.get("buffers", [])):
        if "uri" in b:
            buffers.append(_load_uri(b["uri"], folder, source, f"buffers[{i}]"))
        elif i == 0 and bin_chunk is not None:
            buffers.append(bin_chunk)
        else:
            raise InputError(source, f"buffers[{i}]", "has no uri and there is no GLB binary chunk")
    return GltfDocument(doc=doc, buffers=buffers, source=source)
