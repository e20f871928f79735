"""
End to end: `hierusd render` of a 1.3M-triangle .usdc at 1920x1080 against a moderngl/llvmpipe script doing the same.

    .venv/bin/python benchmarks/bench_end_to_end.py [--rounds 5] [--json out.json]

What a user pays for one image: a fresh process opens the stage, reads the mesh, draws it and
writes an 8-bit PNG. The stage (generated once into the temp folder, like bench_render's meshes)
is a trimesh icosphere of level 8 (655,362 points, 1,310,720 triangles) with authored vertex
normals and a UsdGeom.Camera that both sides render through.

- hierusd: ``hierusd render STAGE -o out.png --size 1920x1080 --camera /World/Cam`` (its kernels
  cached: a warm-up run first, not timed).
- peer: ``python -c PEER`` opening the stage with pxr, reading points, normals and indices as
  numpy views, the camera's view and projection from ``Gf.Camera``, drawing through moderngl on
  Mesa llvmpipe (EGL, headless; Lambert headlight + key light, sRGB encoded in the fragment
  shader), reading back RGBA8 and writing the PNG with OpenImageIO.

The two take turns, `--rounds` times, each a fresh process; wall time is measured around the
process, CPU time and peak RSS from ``os.wait4`` (the process's own rusage). The machine is
shared: the 1-minute load average is printed with the table, and both commands sample the same
stretch of it. `--checkout DIR` runs hierusd from another source tree as well (a before/after row).
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SIZE = (1920, 1080)
LEVEL = 8

PEER = r"""
import sys
import numpy as np
from pxr import Gf, Usd, UsdGeom
import moderngl
from OpenImageIO import ImageBuf, ImageSpec, UINT8

stage_path, out, w, h = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
stage = Usd.Stage.Open(stage_path)
mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/World/Sphere"))
pts = np.asarray(mesh.GetPointsAttr().Get())
nrm = np.asarray(mesh.GetNormalsAttr().Get())
idx = np.asarray(mesh.GetFaceVertexIndicesAttr().Get())
gcam = UsdGeom.Camera(stage.GetPrimAtPath("/World/Cam")).GetCamera(Usd.TimeCode.Default())
frustum = gcam.frustum
view = np.array(frustum.ComputeViewMatrix())          # row-vector form: p' = p . M
proj = np.array(frustum.ComputeProjectionMatrix())
to_world = np.array(frustum.ComputeViewInverse())
ctx = moderngl.create_standalone_context(backend="egl")
prog = ctx.program(vertex_shader='''
#version 330
uniform mat4 VP;
in vec3 in_pos; in vec3 in_nrm;
out vec3 v_n;
void main() { v_n = in_nrm; gl_Position = VP * vec4(in_pos, 1.0); }
''', fragment_shader='''
#version 330
uniform vec3 L0; uniform vec3 L1; uniform vec3 I; uniform vec3 albedo;
in vec3 v_n; out vec4 color;
void main() {
    vec3 n = normalize(v_n);
    if (!gl_FrontFacing) n = -n;
    float s = I.z + I.x * max(dot(n, L0), 0.0) + I.y * max(dot(n, L1), 0.0);
    color = vec4(pow(clamp(albedo * s, 0.0, 1.0), vec3(1.0 / 2.2)), 1.0);
}
''')
# column-vector VP = P V is (V . P) in row form; GLSL reads column-major: hand it the row-form bytes
prog["VP"].write((view @ proj).astype("f4").tobytes())
rot = to_world[:3, :3]  # rows: camera axes in world space (row-vector form)
def world(d):
    v = np.asarray(d, dtype=np.float64) @ rot
    return tuple(v / np.linalg.norm(v))
prog["L0"].value = world((0.0, 0.0, 1.0))
prog["L1"].value = world((0.6, 0.8, 0.45))
prog["I"].value = (0.70, 0.45, 0.12)
prog["albedo"].value = (0.18, 0.18, 0.18)
vbo = ctx.buffer(np.hstack([pts, nrm]).astype("f4").tobytes())
ibo = ctx.buffer(idx.astype("i4").tobytes())
vao = ctx.vertex_array(prog, [(vbo, "3f 3f", "in_pos", "in_nrm")], index_buffer=ibo, index_element_size=4)
fbo = ctx.framebuffer(color_attachments=[ctx.renderbuffer((w, h), components=4, dtype="f1")],
                      depth_attachment=ctx.depth_renderbuffer((w, h)))
fbo.use()
ctx.enable(moderngl.DEPTH_TEST | moderngl.CULL_FACE)
fbo.clear(0.25, 0.26, 0.28, 1.0, depth=1.0)
vao.render(moderngl.TRIANGLES)
rgba = np.frombuffer(fbo.read(components=4, dtype="f1"), dtype=np.uint8).reshape(h, w, 4)[::-1]
buf = ImageBuf(ImageSpec(w, h, 4, UINT8))
buf.set_pixels(buf.roi, np.ascontiguousarray(rgba))
if not buf.write(out):
    raise SystemExit(buf.geterror())
print(float((rgba[:, :, :3] != rgba[0, 0, :3]).any(axis=2).mean()))
"""


def make_stage(path: Path) -> Path:
    """The benchmark stage: an icosphere of `LEVEL` with vertex normals, and a camera framing it."""
    if path.exists():
        return path
    import numpy as np
    import trimesh
    from pxr import Gf, Usd, UsdGeom, Vt

    m = trimesh.creation.icosphere(LEVEL)
    v = m.vertices.astype(np.float32)
    f = m.faces.astype(np.int32)
    n = (m.vertices / np.linalg.norm(m.vertices, axis=1, keepdims=True)).astype(np.float32)
    tmp = path.with_suffix(".tmp.usdc")
    st = Usd.Stage.CreateNew(str(tmp))
    UsdGeom.SetStageUpAxis(st, "Y")
    UsdGeom.SetStageMetersPerUnit(st, 1.0)
    world = UsdGeom.Xform.Define(st, "/World")
    st.SetDefaultPrim(world.GetPrim())
    mesh = UsdGeom.Mesh.Define(st, "/World/Sphere")
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(v))
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(f), 3, np.int32)))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(f.reshape(-1)))
    mesh.CreateNormalsAttr(Vt.Vec3fArray.FromNumpy(n))
    mesh.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    mesh.CreateExtentAttr([Gf.Vec3f(-1, -1, -1), Gf.Vec3f(1, 1, 1)])
    cam = UsdGeom.Camera.Define(st, "/World/Cam")
    eye = Gf.Vec3d(1.6, 1.2, 2.6)
    cam.AddTransformOp().Set(Gf.Matrix4d().SetLookAt(eye, Gf.Vec3d(0, 0, 0), Gf.Vec3d(0, 1, 0)).GetInverse())
    cam.CreateFocalLengthAttr(35.0)
    cam.CreateHorizontalApertureAttr(15.2908 * SIZE[0] / SIZE[1])
    cam.CreateVerticalApertureAttr(15.2908)
    cam.CreateClippingRangeAttr(Gf.Vec2f(0.5, 20.0))
    st.GetRootLayer().Save()
    os.replace(tmp, path)
    return path


def run_measured(cmd: list[str], env: dict) -> dict:
    """One fresh process: wall seconds around it, its own CPU seconds and peak RSS (MB, from os.wait4)."""
    t = time.perf_counter()
    p = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    out = p.stdout.read()
    err = p.stderr.read()
    _, status, ru = os.wait4(p.pid, 0)
    wall = time.perf_counter() - t
    p.returncode = os.waitstatus_to_exitcode(status)
    if p.returncode != 0:
        return {"error": (err.strip().splitlines() or ["?"])[-1]}
    return {"wall": wall, "cpu": ru.ru_utime + ru.ru_stime, "peak_mb": ru.ru_maxrss / 1024.0,
            "out": out.strip().splitlines()[-1] if out.strip() else ""}


def _summary(runs: list) -> dict:
    bad = [r for r in runs if "error" in r]
    if bad:
        return {"error": bad[0]["error"]}
    walls = [r["wall"] for r in runs]
    return {"median_s": statistics.median(walls), "min_s": min(walls), "max_s": max(walls),
            "cpu_s": statistics.median(r["cpu"] for r in runs), "peak_mb": max(r["peak_mb"] for r in runs),
            "runs": len(runs)}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rounds", type=int, default=5, help="processes per command, taking turns (default 5)")
    ap.add_argument("--checkout", help="also time hierusd from this source checkout (a before row: its cli/main.py "
                                       "and hierusd/ first on sys.path)")
    ap.add_argument("--json", help="also write the results here")
    args = ap.parse_args(argv)
    cache = Path(tempfile.gettempdir()) / "hierusd-bench-meshes"
    cache.mkdir(exist_ok=True)
    stage = make_stage(cache / f"ico{LEVEL}-e2e.usdc")
    env = dict(os.environ)
    exe = [sys.executable, "-m", "hierusd.cli.main"]
    cmds = {}
    with tempfile.TemporaryDirectory() as d:
        render = ["render", str(stage), "-o", os.path.join(d, "h.png"), "--size", f"{SIZE[0]}x{SIZE[1]}",
                  "--camera", "/World/Cam"]
        cmds["hierusd"] = (exe + render, env)
        if args.checkout:
            # that tree's cli/ as hierusd.cli (an installed package maps it there)
            boot = (f"import sys; sys.path.insert(0, {args.checkout!r}); import cli, hierusd; "
                    "sys.modules['hierusd.cli'] = hierusd.cli = cli; from cli.main import main; sys.exit(main(sys.argv[1:]))")
            cmds[f"hierusd ({args.checkout})"] = ([sys.executable, "-c", boot] + render, env)
        cmds["llvmpipe"] = ([sys.executable, "-c", PEER, str(stage), os.path.join(d, "p.png"), str(SIZE[0]),
                             str(SIZE[1])], env)
        for name, (cmd, e) in cmds.items():  # warm-up: kernel caches, the page cache, shader caches
            got = run_measured(cmd, e)
            if "error" in got:
                print(f"# {name}: {got['error']}", file=sys.stderr)
        load0 = os.getloadavg()
        runs = {name: [] for name in cmds}
        for _ in range(args.rounds):
            for name, (cmd, e) in cmds.items():
                runs[name].append(run_measured(cmd, e))
        load1 = os.getloadavg()
    res = {name: _summary(r) for name, r in runs.items()}
    peer = res["llvmpipe"]
    print(f"# cores: {os.cpu_count()}; load average {load0[0]:.2f} at start, {load1[0]:.2f} at end; "
          f"{args.rounds} fresh processes each, taking turns")
    print(f"# stage: icosphere level {LEVEL}, 1,310,720 triangles, {SIZE[0]}x{SIZE[1]}, written as PNG")
    head = ("command", "median s", "min s", "max s", "CPU s", "peak MB", "speed-up (median)", "speed-up (min)")
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for name, r in res.items():
        if "error" in r:
            print(f"| {name} | {r['error']} |")
            continue
        up = "" if name == "llvmpipe" or "error" in peer else f"{peer['median_s'] / r['median_s']:.2f}x"
        upm = "" if name == "llvmpipe" or "error" in peer else f"{peer['min_s'] / r['min_s']:.2f}x"
        print(f"| {name} | {r['median_s']:.2f} | {r['min_s']:.2f} | {r['max_s']:.2f} | {r['cpu_s']:.2f} | "
              f"{r['peak_mb']:.0f} | {up} | {upm} |")
    if args.json:
        Path(args.json).write_text(json.dumps({"results": res, "load": [load0, load1]}, indent=1))


if __name__ == "__main__":
    sys.exit(main())
