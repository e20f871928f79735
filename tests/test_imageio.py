"""Image I/O: sRGB encoding, channels, metadata, atomic writes, idiff-compatible comparisons."""
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import pytest

import hierusd.images.imageio as iio
from hierusd.images import srgb
from hierusd.images.imageio import compare_images, contact_sheet, read_channels, read_image, read_metadata, write_animation, write_image
from hierusd.images.srgb import srgb_decode
from hierusd.images.srgb import srgb_encode
from hierusd.raster import Frame

IDIFF = Path(sys.executable).parent / "idiff"
if not IDIFF.exists():
    IDIFF = Path(shutil.which("idiff") or "idiff")


def _srgb_reference(x):
    # IEC 61966-2-1, written out independently
    out = []
    for v in np.ravel(x):
        v = min(max(float(v), 0.0), 1.0)
        e = 12.92 * v if v <= 0.0031308 else 1.055 * v ** (1 / 2.4) - 0.055
        out.append(int(e * 255 + 0.5))
    return np.array(out, np.uint8).reshape(np.shape(x))


def test_srgb_encode_exact_values():
    assert srgb_encode([0.0, 1.0, 0.5, 0.18, 0.0031308, 2.0, -1.0]).tolist() == [0, 255, 188, 118, 10, 255, 0]
    x = np.linspace(0, 1, 4097)
    assert np.array_equal(srgb_encode(x), _srgb_reference(x))
    codes = np.arange(256, dtype=np.uint8)
    assert np.array_equal(srgb_encode(srgb_decode(codes)), codes)  # decode/encode round trip


def test_png_round_trip_is_the_encoded_values(tmp_path):
    rng = np.random.default_rng(0)
    rgba = rng.random((7, 9, 4)).astype(np.float32)
    p = write_image(tmp_path / "a.png", rgba, metadata={"hierusd:stage": "s.usda", "hierusd:time": "3"})
    back = read_image(p)
    assert back.shape == (7, 9, 4)
    assert np.array_equal(np.round(back[..., :3] * 255).astype(np.uint8), srgb_encode(rgba[..., :3]))
    assert np.array_equal(np.round(back[..., 3] * 255).astype(np.uint8),
                          np.floor(rgba[..., 3] * 255 + 0.5).astype(np.uint8))
    assert back[0, 0, 0] == read_image(p)[0, 0, 0]  # row 0 = top, nothing flips
    md = read_metadata(p)
    assert md["hierusd:stage"] == "s.usda" and md["hierusd:time"] == "3"
    # rows are not flipped: a top-row marker stays on top
    img = np.zeros((4, 4, 3), np.float32)
    img[0] = 1
    write_image(tmp_path / "top.png", img)
    assert read_image(tmp_path / "top.png")[0].min() == 1 and read_image(tmp_path / "top.png")[3].max() == 0


def _frame(h=6, w=5):
    rng = np.random.default_rng(1)
    rgba = rng.random((h, w, 4)).astype(np.float32)
    depth = rng.random((h, w)).astype(np.float32) * 10
    depth[0, 0] = np.inf
    n = rng.normal(size=(h, w, 3)).astype(np.float32)
    pid = rng.integers(-1, 5, (h, w)).astype(np.int32)
    return Frame(rgba=rgba, depth=depth, normal=n, prim_id=pid, instance_id=pid * 2)


def test_exr_carries_aovs_as_named_channels(tmp_path):
    f = _frame()
    p = write_image(tmp_path / "f.exr", f, aovs=("depth", "normal", "id"),
                    metadata={"hierusd:camera": "/cams/main"})
    ch = read_channels(p)
    # (EXR keeps channels in its own order: colour first, the rest by name)
    assert list(ch)[:4] == ["R", "G", "B", "A"]
    assert sorted(ch) == sorted(["R", "G", "B", "A", "Z", "N.x", "N.y", "N.z", "id", "instanceId"])
    assert np.array_equal(ch["R"], f.rgba[..., 0] * f.rgba[..., 3])  # EXR colour is premultiplied
    assert np.array_equal(ch["A"], f.rgba[..., 3]) and np.array_equal(ch["Z"], f.depth)
    assert np.isinf(ch["Z"][0, 0])
    assert np.array_equal(ch["N.z"], f.normal[..., 2])
    assert np.array_equal(ch["id"], f.prim_id.astype(np.float32))
    assert np.array_equal(ch["instanceId"], f.instance_id.astype(np.float32))
    assert read_metadata(p)["hierusd:camera"] == "/cams/main"
    again = write_image(tmp_path / "g.exr", f, aovs=("depth", "normal", "id"),
                        metadata={"hierusd:camera": "/cams/main"})
    assert again.read_bytes() == p.read_bytes()  # no time stamp: same frame, same bytes
    t = write_image(tmp_path / "f.tif", f, aovs=("depth",))
    assert np.array_equal(read_image(t)[..., :4], f.rgba)  # TIFF keeps straight alpha
    assert np.array_equal(read_image(t)[..., 4], f.depth)


def test_bad_requests(tmp_path):
    f = _frame()
    with pytest.raises(ValueError, match="float format"):
        write_image(tmp_path / "a.png", f, aovs=("depth",))
    with pytest.raises(ValueError, match="unsupported image format"):
        write_image(tmp_path / "a.bmpx", f)
    with pytest.raises(ValueError, match="unknown AOV"):
        write_image(tmp_path / "a.exr", f, aovs=("beauty",))
    with pytest.raises(ValueError):
        write_image(tmp_path / "a.png", np.zeros((3, 3, 5)))
    assert list(tmp_path.iterdir()) == []


def test_atomic_write_leaves_nothing_on_failure(tmp_path, monkeypatch):
    from hierusd import InputError

    target = tmp_path / "out.png"
    write_image(target, np.zeros((4, 4, 3), np.float32))
    before = target.read_bytes()
    monkeypatch.setenv("HIERUSD_FAULT", "enospc:40")  # the disk is full after 40 bytes of the file
    with pytest.raises(InputError, match=r"out.png: cannot write: no space left on device$"):
        write_image(target, np.ones((4, 4, 3), np.float32))
    assert target.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.png"]
    monkeypatch.delenv("HIERUSD_FAULT")

    def broken(path, write_fn):
        raise OSError(f"{path}: cannot encode the image: the encoded image is incomplete")

    monkeypatch.setattr(iio, "_encode", broken)
    with pytest.raises(OSError, match="incomplete"):
        write_image(target, np.ones((4, 4, 3), np.float32))
    with pytest.raises(OSError):
        write_image(tmp_path / "new.exr", np.ones((4, 4, 3), np.float32))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.png"]
    assert target.read_bytes() == before


def test_images_are_encoded_in_memory_to_the_same_bytes_as_a_file(tmp_path):
    """The in-memory encoder gives the bytes OpenImageIO writes to a file of its own (GIF is left out:
    OpenImageIO's GIF writer gives different bytes for the same pixels from one write to the next)."""
    import OpenImageIO as oiio

    rgba = np.random.default_rng(3).random((12, 10, 4)).astype(np.float32)
    for ext in (".png", ".exr", ".tif", ".jpg", ".webp"):
        out = write_image(tmp_path / f"a{ext}", rgba)
        pixels, names = iio._pixels(out, rgba, ())
        spec = iio._image_spec(out, pixels, names, None, None)
        direct = tmp_path / f"direct{ext}"
        o = oiio.ImageOutput.create(str(direct))
        assert o.open(str(direct), spec) and o.write_image(np.ascontiguousarray(pixels)) and o.close()
        assert out.read_bytes() == direct.read_bytes(), ext


def _idiff(a, b, *flags):
    r = subprocess.run([str(IDIFF), *flags, str(a), str(b)], capture_output=True, text=True)
    return {0: "PASS", 1: "WARNING", 2: "FAILURE"}.get(r.returncode, f"rc{r.returncode}")


@pytest.mark.skipif(not IDIFF.exists(), reason="idiff executable not found next to the interpreter")
@pytest.mark.parametrize("kw,flags", [
    ({}, []),
    ({"fail": 0.05}, ["-fail", "0.05"]),
    ({"fail": 0.05, "warn": 0.01}, ["-fail", "0.05", "-warn", "0.01"]),
    ({"fail": 0.01, "failpercent": 10}, ["-fail", "0.01", "-failpercent", "10"]),
    ({"fail": 0.01, "failpercent": 30}, ["-fail", "0.01", "-failpercent", "30"]),
    ({"fail": 1.0, "hardfail": 0.1}, ["-fail", "1", "-hardfail", "0.1"]),
    ({"fail": 0.01, "allowfailures": 20}, ["-fail", "0.01", "-allowfailures", "20"]),
    ({"fail": 0.01, "allowfailures": 5}, ["-fail", "0.01", "-allowfailures", "5"]),
    ({"fail": 0.01, "allowfailures": 21}, ["-fail", "0.01", "-allowfailures", "21"]),
    ({"fail": 0.1, "hardfail": 0.15}, ["-fail", "0.1", "-hardfail", "0.15"]),
    ({"fail": 0.01, "failpercent": 50, "hardfail": 0.15}, ["-fail", "0.01", "-failpercent", "50", "-hardfail", "0.15"]),
    ({"fail": 0.01, "failpercent": 50, "hardfail": 0.25}, ["-fail", "0.01", "-failpercent", "50", "-hardfail", "0.25"]),
    ({"fail": 0.01, "failpercent": 26}, ["-fail", "0.01", "-failpercent", "26"]),
    ({"fail": 0.01, "failpercent": 27}, ["-fail", "0.01", "-failpercent", "27"]),
    ({"fail": 1, "warn": 1, "hardwarn": 0.1}, ["-fail", "1", "-warn", "1", "-hardwarn", "0.1"]),
    ({"fail": 1, "warn": 0.1, "hardwarn": 0.1}, ["-fail", "1", "-warn", "0.1", "-hardwarn", "0.1"]),
    ({"fail": 0.01, "allowfailures": 21, "hardfail": 0.1}, ["-fail", "0.01", "-allowfailures", "21", "-hardfail", "0.1"]),
    ({"fail": 0.01, "warn": 0.05, "allowfailures": 21}, ["-fail", "0.01", "-warn", "0.05", "-allowfailures", "21"]),
    ({"fail": 0.5, "warn": 0.1, "hardwarn": 0.15}, ["-fail", "0.5", "-warn", "0.1", "-hardwarn", "0.15"]),
    ({"fail": 0.5, "warn": 0.01, "warnpercent": 30}, ["-fail", "0.5", "-warn", "0.01", "-warnpercent", "30"]),
    ({"fail": 0.5, "warn": 0.1, "warnpercent": 1}, ["-fail", "0.5", "-warn", "0.1", "-warnpercent", "1"]),
    ({"fail": 0.25, "warn": 0.01, "hardwarn": 0.1}, ["-fail", "0.25", "-warn", "0.01", "-hardwarn", "0.1"]),
    ({"fail": 0.01, "allowfailures": 3, "hardfail": 0.1}, ["-fail", "0.01", "-allowfailures", "3", "-hardfail", "0.1"]),
])
def test_compare_agrees_with_idiff(tmp_path, kw, flags):
    a = np.full((8, 10, 3), 0.5, np.float32)
    b = a.copy()
    b[:2, :, 0] += 0.03     # 20 pixels (25%) off by 0.03
    b[7, 9, 1] += 0.2       # one pixel off by 0.2
    pa, pb = tmp_path / "a.exr", tmp_path / "b.exr"
    write_image(pa, a)
    write_image(pb, b)
    res = compare_images(pa, pb, **kw)
    assert res.status == _idiff(pa, pb, *flags)
    assert res.passed == (res.status != "FAILURE")
    assert res.maxerror == pytest.approx(0.2, abs=1e-6) and (res.maxx, res.maxy) == (9, 7)


def test_compare_identical_different_and_diff_image(tmp_path):
    a = np.random.default_rng(2).random((5, 6, 4)).astype(np.float32)
    r = compare_images(a, a)
    assert r.passed and r.status == "PASS" and r.maxerror == 0 and r.nfail == 0
    r = compare_images(a, a[:4])
    assert not r.passed and "size" in r.reason
    b = a.copy()
    b[1, 2, 0] += 0.5
    r = compare_images(a, b, fail=0.1, diff=tmp_path / "d.exr")
    assert not r.passed and r.nfail == 1 and r.npixels == 30
    d = read_image(tmp_path / "d.exr")
    assert d[1, 2, 0] == pytest.approx(0.5, abs=1e-6) and np.count_nonzero(d) == 1


def test_write_animation_gif(tmp_path):
    frames = [np.full((16, 20, 3), i / 4, np.float32) for i in range(5)]
    p = write_animation(tmp_path / "t.gif", frames, fps=10)
    inp = oiio.ImageInput.open(str(p))
    n = 0
    while inp.seek_subimage(n, 0):
        n += 1
    assert n == 5
    inp.seek_subimage(0, 0)
    num, den = inp.spec().getattribute("FramesPerSecond")
    assert num / den == pytest.approx(10)
    inp.close()
    with pytest.raises(ValueError, match="written as .gif or .webp"):
        write_animation(tmp_path / "t.mp4", frames, fps=10)
    with pytest.raises(ValueError):
        write_animation(tmp_path / "u.gif", [frames[0], np.zeros((4, 4, 3))], fps=10)
    assert sorted(x.name for x in tmp_path.iterdir()) == ["t.gif"]


def test_write_animation_webp_decodes_to_every_frame_exactly(tmp_path):
    """Animated WebP, read back by libwebp's own demuxer (through Pillow: OpenImageIO's reader
    returns the first frame for every subimage): every frame, lossless, alpha kept, timing, loop."""
    from PIL import Image

    rng = np.random.default_rng(1)
    frames = [rng.random((20, 30, 4)).astype(np.float32) for _ in range(5)]
    for f in frames:
        f[..., 3] = 1
    frames[2][3:6, 4:9, 3] = 0.5  # straight alpha survives
    p = write_animation(tmp_path / "t.webp", frames, fps=8, loop=3)
    with Image.open(p) as im:
        assert (im.format, im.n_frames, im.is_animated, im.info["loop"]) == ("WEBP", 5, True, 3)
        for k, f in enumerate(frames):
            im.seek(k)
            assert np.array_equal(np.asarray(im.convert("RGBA")), srgb.encode8(f))
            assert im.info["duration"] == 125
    grey = [np.full((6, 7), v, np.float32) for v in (0.1, 0.9)]  # one channel: shown as grey RGB
    write_animation(tmp_path / "g.webp", grey, fps=2)
    with Image.open(tmp_path / "g.webp") as im:
        im.seek(1)
        a = np.asarray(im.convert("RGB"))
        g = grey[1]
        assert np.array_equal(a, srgb.encode8(np.dstack([g, g, g, np.ones_like(g)]))[..., :3])
    assert write_animation(tmp_path / "t.webp", frames[:2], fps=8).read_bytes() == \
        write_animation(tmp_path / "u.webp", frames[:2], fps=8).read_bytes()  # deterministic


def test_webp_container_errors():
    from hierusd.images import _webp

    for bad, why in ((b"nope", "not a WebP"), (b"RIFF\x20\0\0\0WEBPVP8L\x40\0\0\0ab", "truncated"),
                     (b"RIFF\x0c\0\0\0WEBPJUNK\0\0\0\0", "no image chunk")):
        with pytest.raises(ValueError, match=why):
            _webp.image_chunks(bad)
    with pytest.raises(ValueError, match="1..16384"):
        _webp.animated([b""], 20000, 10, 100)
    with pytest.raises(ValueError, match="duration"):
        _webp.animated([b""], 10, 10, 0)
    assert _webp.chunk(b"ABCD", b"xyz") == b"ABCD\x03\0\0\0xyz\0"


def test_png_metadata_and_pixels_round_trip(tmp_path):
    """PNGs (OpenImageIO, unfiltered rows): the encoded values exactly, straight alpha kept, the
    metadata as strings, UTF-8 included; same input, same bytes."""
    rng = np.random.default_rng(3)
    img = rng.random((9, 13, 4)).astype(np.float32)
    img[2:4, 3:7, 3] = 0.25
    md = {"hierusd:stage": "/tmp/ünï/a.usda", "hierusd:frame": "3"}
    p = write_image(tmp_path / "a.png", img, metadata=md)
    assert np.array_equal(np.round(read_image(p) * 255).astype(np.uint8), srgb.encode8(img))
    got = read_metadata(p)
    assert {k: got[k] for k in md} == md
    assert write_image(tmp_path / "b.png", img, metadata=md).read_bytes() == p.read_bytes()


def test_still_webp_is_lossless_unless_a_quality_is_given(tmp_path):
    rng = np.random.default_rng(2)
    img = rng.random((12, 16, 4)).astype(np.float32)
    img[..., 3] = 1
    write_image(tmp_path / "a.webp", img)
    assert np.array_equal(read_image(tmp_path / "a.webp"), read_image(write_image(tmp_path / "a.png", img))[..., :3])
    write_image(tmp_path / "b.webp", img, quality=50)
    assert not np.array_equal(read_image(tmp_path / "b.webp"), read_image(tmp_path / "a.webp"))


def test_contact_sheet_layout_and_labels():
    imgs = [np.full((40, 60, 3), 0.2, np.float32) for _ in range(5)]
    plain = contact_sheet(imgs, labels=[""] * 5, columns=3, pad=4)
    assert plain.shape == (2 * 40 + 3 * 4, 3 * 60 + 4 * 4, 4)
    assert np.allclose(plain[4:44, 4:64, :3], 0.2)  # first cell
    assert np.allclose(plain[48:88, 132:192, :3], 0.0)  # the empty sixth cell
    sheet = contact_sheet(imgs, columns=3, pad=4)  # default labels: frame numbers
    diff = np.abs(sheet - plain).sum(-1) > 0
    for cell in range(5):
        r, c = divmod(cell, 3)
        y, x = 4 + r * 44, 4 + c * 64
        assert diff[y:y + 40, x:x + 60].any(), f"cell {cell} has no label"


def test_read_linear_then_write_gives_the_same_png(tmp_path):
    """read_image(linear=True) is what write_image takes: a PNG round-trips pixel for pixel."""
    rng = np.random.default_rng(3)
    rgba = np.concatenate([rng.random((8, 8, 3)), np.ones((8, 8, 1))], axis=2).astype(np.float32)
    write_image(tmp_path / "a.png", rgba)
    back = read_image(tmp_path / "a.png", linear=True)
    write_image(tmp_path / "b.png", back)
    assert np.array_equal(read_image(tmp_path / "a.png"), read_image(tmp_path / "b.png"))
    assert not np.allclose(read_image(tmp_path / "a.png")[..., :3], back[..., :3], atol=1e-3)  # really decoded
    assert np.array_equal(back[..., 3], np.ones((8, 8), np.float32))  # alpha untouched
