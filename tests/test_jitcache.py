"""numba's kernel cache follows every file of the rasteriser, not only the kernel's own (hierusd.raster._jitcache)."""
import os
import subprocess
import sys
import textwrap

from hierusd.raster import _jitcache


def test_sync_drops_only_this_packages_files_of_a_stale_folder(tmp_path):
    names = ["kernels.raster_tiles-190.py311.nbi", "kernels.raster_tiles-190.py311.1.nbc",
             "vertex.tight_box-381.py311.nbi", "unrelated.f-3.py311.nbi", "kernels.cpython-311.pyc"]
    for n in names:
        (tmp_path / n).write_bytes(b"x")
    removed = _jitcache.sync([str(tmp_path)], "d1", ["kernels", "vertex"])
    assert sorted(removed) == sorted(names[:3])
    assert sorted(os.listdir(tmp_path)) == sorted([_jitcache.STAMP, "unrelated.f-3.py311.nbi", "kernels.cpython-311.pyc"])
    assert (tmp_path / _jitcache.STAMP).read_text().strip() == "d1"
    # same digest: new cache files stay
    (tmp_path / names[0]).write_bytes(b"y")
    assert _jitcache.sync([str(tmp_path)], "d1", ["kernels", "vertex"]) == []
    assert (tmp_path / names[0]).exists()
    # another digest (an upgrade): dropped again
    assert _jitcache.sync([str(tmp_path)], "d2", ["kernels", "vertex"]) == [names[0]]
    # a folder that is not there yet (numba creates it when it first caches) is made and stamped, so
    # that the kernels cached into it next are not taken for stale ones by the run after
    assert _jitcache.sync([str(tmp_path / "new")], "d2", ["kernels"]) == []
    assert (tmp_path / "new" / _jitcache.STAMP).read_text().strip() == "d2"
    (tmp_path / "new" / names[0]).write_bytes(b"z")
    assert _jitcache.sync([str(tmp_path / "new")], "d2", ["kernels"]) == []


def test_digest_covers_every_source_file(tmp_path):
    for name in ("kernels.py", "vertex.py"):
        (tmp_path / name).write_text("x = 1\n")
    d0 = _jitcache.source_digest(tmp_path)
    (tmp_path / "vertex.py").write_text("x = 2\n")
    d1 = _jitcache.source_digest(tmp_path)
    (tmp_path / "shading.py").write_text("")
    assert len({d0, d1, _jitcache.source_digest(tmp_path)}) == 3
    assert _jitcache.source_digest() == _jitcache.source_digest()


def test_the_real_packages_cache_folder_is_stamped():
    from hierusd.raster import framebuffer, kernels, pipeline, shading, vertex

    folders = _jitcache.cache_folders([framebuffer, kernels, pipeline, shading, vertex])
    assert folders, "no cache=True kernels found"
    for folder in folders:
        stamp = os.path.join(folder, _jitcache.STAMP)
        if os.access(folder, os.W_OK):
            with open(stamp) as fh:
                assert fh.read().strip() == _jitcache.source_digest()


HELPER = "from numba import njit\n\n@njit(cache=True)\ndef h(x):\n    return x + {k}\n"
KERNEL = "from numba import njit\nfrom .helper import h\n\n@njit(cache=True)\ndef k(x):\n    return h(x) * 10\n"
RUN = textwrap.dedent("""
    import sys
    sys.path.insert(0, sys.argv[1])
    from hierusd.raster import _jitcache
    import pkg.helper, pkg.kernel
    from pathlib import Path
    if sys.argv[2] == "sync":
        _jitcache.sync(_jitcache.cache_folders([pkg.helper, pkg.kernel]),
                       _jitcache.source_digest(Path(sys.argv[1]) / "pkg"), ["helper", "kernel"])
    print(pkg.kernel.k(1))
""")


def test_a_changed_helper_file_recompiles_the_kernel_that_inlines_it(tmp_path):
    """The hazard itself, on a two-file package: only the helper's file changes between runs."""
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "kernel.py").write_text(KERNEL)
    env = dict(os.environ)
    env.pop("NUMBA_CACHE_DIR", None)
    env.pop("NUMBA_DISABLE_JIT", None)

    def run(k, mode):
        (pkg / "helper.py").write_text(HELPER.format(k=k))
        out = subprocess.run([sys.executable, "-c", RUN, str(tmp_path), mode], capture_output=True, text=True,
                             env=env, timeout=120)
        assert out.returncode == 0, out.stderr
        return int(out.stdout.split()[-1])

    assert run(1, "sync") == 20
    assert run(2, "sync") == 30  # numba alone would load the cached k, with the old h inlined: 20
    assert run(2, "sync") == 30


STALE = textwrap.dedent("""
    import os, sys
    import hierusd.raster as r
    from hierusd.raster import _jitcache
    (folder,) = _jitcache.cache_folders([r.kernels])
    if sys.argv[1] == "plant":
        for name in sys.argv[2:]:
            open(os.path.join(folder, name), "w").close()
        with open(os.path.join(folder, _jitcache.STAMP), "w") as fh:
            fh.write("another version\\n")
    print(folder)
""")


def test_an_upgrade_drops_the_cache_files_of_every_module_of_the_package(tmp_path):
    """The material passes' kernels are cached under materialpass, brdf, surface and textures, modules the
    package's import does not name: a new version's import drops theirs too, and nothing of anyone else's."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    env.pop("NUMBA_DISABLE_JIT", None)
    ours = [f"{m}.f-10.py311.nbi" for m in ("brdf", "materialpass", "surface", "textures", "kernels")]
    ours.append("textures.lookup-120.py311.1.nbc")
    theirs = ["other.f-3.py311.nbi", "brdfx.g-1.py311.nbc"]

    def run(*args):
        out = subprocess.run([sys.executable, "-c", STALE, *args], capture_output=True, text=True, env=env,
                             timeout=120)
        assert out.returncode == 0, out.stderr
        return out.stdout.split()[-1]

    folder = run("plant", *ours, *theirs)
    assert set(ours + theirs) <= set(os.listdir(folder))
    run("look")  # the next process: the digest differs, so the package's cache files go before any loads
    left = set(os.listdir(folder))
    assert not (set(ours) & left), sorted(set(ours) & left)
    assert set(theirs) <= left
    assert open(os.path.join(folder, _jitcache.STAMP)).read().strip() == _jitcache.source_digest()
    for name in ("brdf", "materialpass", "surface", "textures", "kernels", "vertex", "shading", "encode"):
        assert name in _jitcache.package_stems()
