"""
Render benchmark: hierusd's rasteriser vs Mesa llvmpipe (moderngl, headless EGL).

    .venv/bin/python benchmarks/bench_render.py [--quick] [--json out.json]

Same meshes (trimesh icospheres, a 2k-triangle torus x 1000 instances), same camera,
same resolution, same shading (Lambert headlight + key light, smooth normals), readback
included (peer: float RGBA + depth copied out of the framebuffer; hierusd: the Frame's
float RGBA + depth + ids, numpy arrays in host memory already, so nothing to copy). Each
(workload, size, renderer) runs in processes of its own, so that peak memory (ru_maxrss
above the process's baseline after the meshes are loaded) is its own: `--rounds` (3)
processes per renderer, the two renderers taking turns, 9 frames each after the first;
the medians are over all the frames of a renderer's rounds.

Peer set-up: apt-get install -y libegl1 libegl-mesa0 libgl1-mesa-dri; pip install moderngl
(the ``bench`` extra).

Columns: median and best wall ms/frame over the repetitions (first frame excluded), the
median CPU ms/frame of the processes (all its threads: on a shared machine this is the
steadier number) and the speed-up by CPU time, the first frame in a fresh process (hierusd: loading the cached JIT
kernels; llvmpipe: context, shader compile, upload), peak RSS growth in MB, and the
covered fraction of the image for both (they must agree), and the 1-minute load average
after the row. The load average is printed: the machine is shared, and both renderers
compete for the same 2 cores. The summary lines count the workloads meeting the 2.5x target.

The noise guard: a shared machine's load comes in bursts of seconds, which a median over
separate processes catches unevenly (one renderer's rounds may meet a burst the other's
missed). So each row also runs both renderers in one process, frame for frame in turns
(`--pairs` pairs; which goes first alternates), and reports the median of the per-pair
ratios, with its lower quartile: two frames drawn a few milliseconds apart see the same load,
so the ratio keeps little of it ("speed-up paired (q1)"). The target is met by paired frames
when that median ratio is at least 2.5x.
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
WORKLOADS = {
    "ico-20k": ("ico", 5, 1),
    "ico-320k": ("ico", 7, 1),
    "ico-1.3M": ("ico", 8, 1),
    "torus-2k x1000": ("torus", 0, 1000),
}
SIZES = [(512, 512), (1920, 1080)]
#: issue 3's target: at least this many times faster than llvmpipe on every workload
TARGET = 2.5


def make_mesh(kind: str, level: int, cache: Path):
    import numpy as np
    import trimesh
    f = cache / f"{kind}{level}.npz"
    if f.exists():
        d = np.load(f)
        return d["v"], d["f"], d["n"]
    if kind == "ico":
        m = trimesh.creation.icosphere(level)
        n = m.vertices / np.linalg.norm(m.vertices, axis=1, keepdims=True)
    else:
        m = trimesh.creation.torus(major_radius=1.0, minor_radius=0.35, major_sections=32, minor_sections=32)
        # analytic torus normals (no scipy needed)
        v = m.vertices
        ring = v.copy()
        ring[:, 2] = 0
        ring /= np.linalg.norm(ring, axis=1, keepdims=True)
        n = v - ring * 1.0
        n /= np.linalg.norm(n, axis=1, keepdims=True)
    v, fa, n = m.vertices.astype("f4"), m.faces.astype("i4"), n.astype("f4")
    np.savez(f, v=v, f=fa, n=n)
    return v, fa, n


def instances(count: int):
    import numpy as np
    from hierusd.geometry.xforms import rotate_x, rotate_y, scale, translate
    if count == 1:
        return np.eye(4)[None]
    rng = np.random.default_rng(5)
    side = int(np.ceil(count ** (1 / 3)))
    mats = []
    for i in range(count):
        x, y, z = i % side, (i // side) % side, i // (side * side)
        p = (np.array([x, y, z]) - (side - 1) / 2) * 2.6
        mats.append(translate(p) @ rotate_y(rng.uniform(0, 360)) @ rotate_x(rng.uniform(0, 360)) @ scale(0.9))
    return np.array(mats)


def camera_for(inst, size):
    import numpy as np
    from hierusd.geometry.camera import frame_bounds
    r = 1.0 if len(inst) == 1 else np.abs(inst[:, :3, 3]).max() + 1.4
    # the framing every table in this project was measured with (the bound's sphere, margin 1.05)
    return frame_bounds(np.array([[-r] * 3, [r] * 3]), "Y", 30, 20, aspect=size[0] / size[1],
                        fit="sphere", margin=1.05)


def rss_mb():
    import resource
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def setup_hierusd(v, f, n, inst, size):
    """hierusd's frame of the workload, as a function drawing it (the Frame's arrays are the result)."""
    from hierusd.geometry.drawlist import DrawList, MeshBatch
    from hierusd.raster import render
    dl = DrawList([MeshBatch(points=v, triangles=f, normals=n, instances=inst, color=(0.7, 0.5, 0.3))])
    cam = camera_for(inst, size)

    def draw():
        fr = render(dl, cam, size[0], size[1])
        # no readback step: the Frame's arrays are host memory the caller owns (the peer's
        # read is its copy out of the driver); reading them again would time numpy, not us
        _ = (fr.rgba[0, 0, 0], fr.depth[0, 0])
        return fr
    return draw


def run_hierusd(v, f, n, inst, size, reps):
    import hierusd.raster  # noqa: F401  (imported before the baseline, as the peer's moderngl)
    base = rss_mb()
    draw = setup_hierusd(v, f, n, inst, size)
    times, cpu = [], []
    for i in range(reps + 1):
        t, c = time.perf_counter(), time.process_time()
        fr = draw()
        times.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    cov = float((fr.prim_id >= 0).mean())
    return times, cpu, rss_mb() - base, cov


VS = """
#version 330
uniform mat4 VP;
in vec3 in_pos; in vec3 in_nrm; in mat4 in_model; in mat3 in_nmat;
out vec3 v_n;
void main() {
    v_n = in_nmat * in_nrm;
    gl_Position = VP * in_model * vec4(in_pos, 1.0);
}
"""
FS = """
#version 330
uniform vec3 L0; uniform vec3 L1; uniform vec3 I; uniform vec3 albedo;
in vec3 v_n; out vec4 color;
void main() {
    vec3 n = normalize(v_n);
    float s = I.z + I.x * max(dot(n, L0), 0.0) + I.y * max(dot(n, L1), 0.0);
    color = vec4(albedo * s, 1.0);
}
"""


def setup_llvmpipe(v, f, n, inst, size):
    """The peer's frame of the workload: (draw function returning (rgba, depth), renderer name)."""
    import moderngl
    import numpy as np
    from hierusd.geometry.camera import projection_matrix
    from hierusd.raster import Lights
    from hierusd.raster.vertex import normal_matrices
    cam = camera_for(inst, size)
    ctx = moderngl.create_standalone_context(backend="egl")
    renderer = ctx.info["GL_RENDERER"]
    prog = ctx.program(vertex_shader=VS, fragment_shader=FS)
    VP = projection_matrix(cam, size[0] / size[1]) @ cam.view
    prog["VP"].write(VP.T.astype("f4").tobytes())  # GLSL is column-major: column form transposed = rows
    dirs, ints = Lights().world(cam.to_world)
    prog["L0"].value = tuple(dirs[0])
    prog["L1"].value = tuple(dirs[1])
    prog["I"].value = (float(ints[0]), float(ints[1]), Lights().ambient)
    prog["albedo"].value = (0.7, 0.5, 0.3)
    vbo = ctx.buffer(np.hstack([v, n]).astype("f4").tobytes())
    ibo = ctx.buffer(f.astype("i4").tobytes())
    mbo = ctx.buffer(np.ascontiguousarray(np.transpose(inst, (0, 2, 1))).astype("f4").tobytes())
    # per-instance normal matrices computed once, as hierusd keeps them with the batch (not per vertex)
    nmat, _ = normal_matrices(inst)
    nbo = ctx.buffer(np.ascontiguousarray(np.transpose(nmat, (0, 2, 1))).astype("f4").tobytes())
    vao = ctx.vertex_array(prog, [(vbo, "3f 3f", "in_pos", "in_nrm"), (mbo, "16f/i", "in_model"),
                                  (nbo, "9f/i", "in_nmat")],
                           index_buffer=ibo, index_element_size=4)
    fbo = ctx.framebuffer(color_attachments=[ctx.renderbuffer(size, components=4, dtype="f4")],
                          depth_attachment=ctx.depth_renderbuffer(size))
    fbo.use()
    ctx.enable(moderngl.DEPTH_TEST | moderngl.CULL_FACE)

    def draw():
        fbo.clear(0.05, 0.055, 0.065, 1.0, depth=1.0)
        vao.render(moderngl.TRIANGLES, instances=len(inst))
        rgba = np.frombuffer(fbo.read(components=4, dtype="f4"), dtype="f4")
        depth = np.frombuffer(fbo.read(components=1, attachment=-1, dtype="f4"), dtype="f4")
        return rgba, depth
    return draw, renderer


def run_llvmpipe(v, f, n, inst, size, reps):
    import moderngl  # noqa: F401  (imported before the baseline)
    from hierusd.raster import Lights  # noqa: F401  (its camera and lights: not the peer's memory)
    base = rss_mb()
    t0 = time.perf_counter()
    draw, renderer = setup_llvmpipe(v, f, n, inst, size)
    setup = time.perf_counter() - t0
    times, cpu = [], []
    for i in range(reps + 1):
        t, c = time.perf_counter(), time.process_time()
        rgba, depth = draw()
        times.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    times[0] += setup
    cov = float((depth.reshape(size[1], size[0]) < 1.0).mean())
    return times, cpu, rss_mb() - base, cov, renderer


def run_paired(v, f, n, inst, size, reps):
    """
    Both renderers in one process, frame for frame in turns (which goes first alternates): each
    pair samples the same moment of the machine's load, so their ratio keeps little of its noise.
    """
    import statistics as st
    h = setup_hierusd(v, f, n, inst, size)
    p, _ = setup_llvmpipe(v, f, n, inst, size)
    h()
    p()  # first frames: kernel loads, shader compiles
    th, tp = [], []
    for i in range(reps):
        for which in ((h, th), (p, tp)) if i % 2 == 0 else ((p, tp), (h, th)):
            t = time.perf_counter()
            which[0]()
            which[1].append(time.perf_counter() - t)
    ratios = [b / a for a, b in zip(th, tp)]
    return {"ratio": st.median(ratios), "ratio_q1": float(sorted(ratios)[len(ratios) // 4]),
            "hierusd_ms": st.median(th) * 1e3, "llvmpipe_ms": st.median(tp) * 1e3, "pairs": reps}


def child(args):
    import numpy as np
    kind, level, count = WORKLOADS[args.workload]
    cache = Path(args.cache)
    v, f, n = make_mesh(kind, level, cache)
    inst = instances(count)
    size = tuple(args.size)
    if args.renderer == "paired":
        print(json.dumps(run_paired(v, f, n, inst, size, args.reps)))
        return
    if args.renderer == "hierusd":
        times, cpu, mem, cov = run_hierusd(v, f, n, inst, size, args.reps)
        extra = {}
    else:
        times, cpu, mem, cov, renderer = run_llvmpipe(v, f, n, inst, size, args.reps)
        extra = {"renderer": renderer}
    print(json.dumps(dict(first_ms=times[0] * 1e3, times_ms=[t * 1e3 for t in times[1:]],
                          cpu_list_ms=[c * 1e3 for c in cpu[1:]],
                          peak_mb=mem, coverage=cov, triangles=int(len(f) * len(inst)), **extra)))


def _pooled(runs: list) -> dict:
    """One renderer's rounds of a row: medians over all their frames, the first frame and peak memory per process (median, max)."""
    bad = [r for r in runs if "error" in r]
    if bad:
        return bad[0]
    times = [t for r in runs for t in r["times_ms"]]
    cpu = [c for r in runs for c in r["cpu_list_ms"]]
    out = dict(runs[0])
    for k in ("times_ms", "cpu_list_ms"):
        out.pop(k)
    out.update(median_ms=statistics.median(times), min_ms=min(times), cpu_ms=statistics.median(cpu),
               first_ms=statistics.median(r["first_ms"] for r in runs), peak_mb=max(r["peak_mb"] for r in runs),
               frames=len(times), processes=len(runs))
    return out


def start_to_png(cache_dir: str | None) -> float:
    """Wall seconds from process start to a written 512x512 PNG of samples/stages/gprims.usda (the CLI)."""
    exe = Path(sys.executable).parent / "hierusd"
    stage = ROOT / "samples" / "stages" / "gprims.usda"
    env = dict(os.environ)
    if cache_dir:
        env["NUMBA_CACHE_DIR"] = cache_dir
    with tempfile.TemporaryDirectory() as d:
        t = time.perf_counter()
        subprocess.run([str(exe), "render", str(stage), "-o", os.path.join(d, "x.png"), "--size", "512x512"],
                       check=True, env=env, capture_output=True)
        return time.perf_counter() - t


def looks_rows(cache: Path, size=(512, 512), reps: int = 9) -> list:
    """
    Issue 16's costs, measured in one process, the configurations taking turns frame by frame:
    the 320k-triangle icosphere untextured vs. with one 2048^2 texture on its diffuseColor (its st
    from the sphere's longitude and latitude), and lit by the camera light vs. the stage's lights
    (one distant light and a dome). Returns rows (name, median ms, ratio to its baseline).
    """
    import numpy as np
    from hierusd.geometry import looks
    from hierusd.geometry.drawlist import DrawList, MeshBatch
    from hierusd.raster import render
    from hierusd.raster.lighting import Lighting

    v, f, n = make_mesh("ico", 7, cache)
    st = np.stack([np.arctan2(v[:, 0], v[:, 2]) / (2 * np.pi) + 0.5, np.arccos(np.clip(v[:, 1], -1, 1)) / np.pi], 1)
    varyings = np.zeros((1, len(v), 4), np.float32)
    varyings[0, :, :2] = st
    yy, xx = np.mgrid[0:2048, 0:2048] / 2048.0
    img = np.stack([0.5 + 0.5 * np.sin(40 * xx), 0.5 + 0.5 * np.sin(30 * yy), 0.5 + 0.25 * np.sin(50 * (xx + yy))],
                   -1).astype(np.float32)
    ts = looks.TextureSet.build([("bench", img)], [[0]])
    table = looks.default_table()
    row = looks.constant_row(0.0)
    row[looks.C_KIND], row[looks.C_SLOT], row[looks.C_WIDTH], row[looks.C_TEX] = looks.K_TEXTURE, 0, 3, 0
    row[looks.C_WRAP_S] = row[looks.C_WRAP_T] = looks.WRAP_REPEAT
    table[looks.I_DIFFUSE] = row
    textured = looks.Material(table=table, primvars=("st",), name="/bench/textured", st_slot=0)
    plain_m = looks.Material(table=looks.default_table(), primvars=(), name="/bench/plain")
    inst = np.eye(4)[None]
    dls = {
        "displayColor": DrawList([MeshBatch(points=v, triangles=f, normals=n, instances=inst, color=(0.7, 0.5, 0.3))]),
        "untextured": DrawList([MeshBatch(points=v, triangles=f, normals=n, instances=inst, material=plain_m)]),
        "textured 2048^2": DrawList([MeshBatch(points=v, triangles=f, normals=n, instances=inst, material=textured,
                                               varyings=varyings)], textures=ts),
    }
    scene = looks.SceneLights(lights=[looks.light_row(looks.L_DISTANT, (0, 0, 0), (-0.3, -1, -0.5), (2.0,) * 3,
                                                      falloff=0)],
                              dome=looks.Environment.constant((0.3, 0.35, 0.4)), names=("/sun", "/sky"))
    configs = {"displayColor, studio rig": ("displayColor", Lighting("studio")),
               "displayColor, camera light": ("displayColor", Lighting("camera")),
               "camera light": ("untextured", Lighting("camera")),
               "stage lights (distant + dome)": ("untextured", Lighting("stage", scene=scene)),
               "textured 2048^2 (camera light)": ("textured 2048^2", Lighting("camera"))}
    cam = camera_for(inst, size)
    times: dict = {k: [] for k in configs}
    for k, (dl, lt) in configs.items():  # first frames: compile / load the kernels
        render(dls[dl], cam, size[0], size[1], lights=lt)
    for _ in range(reps):
        for k, (dl, lt) in configs.items():
            t = time.perf_counter()
            render(dls[dl], cam, size[0], size[1], lights=lt)
            times[k].append(time.perf_counter() - t)
    med = {k: statistics.median(t) * 1e3 for k, t in times.items()}
    return [("ico-320k displayColor, studio rig (the plain pass)", med["displayColor, studio rig"],
             med["displayColor, studio rig"] / med["camera light"]),
            ("ico-320k displayColor, camera light (the plain pass)", med["displayColor, camera light"],
             med["displayColor, camera light"] / med["camera light"]),
            ("ico-320k untextured UsdPreviewSurface, camera light", med["camera light"], 1.0),
            ("ico-320k, one 2048^2 texture", med["textured 2048^2 (camera light)"],
             med["textured 2048^2 (camera light)"] / med["camera light"]),
            ("ico-320k, stage lights: distant + dome", med["stage lights (distant + dome)"],
             med["stage lights (distant + dome)"] / med["camera light"])]


def print_looks(cache: Path, size=(512, 512), reps: int = 9) -> None:
    from hierusd.geometry import looks

    rows = looks_rows(cache, size, reps)
    print(f"\n# materials and lights, {size[0]}x{size[1]}, one process, configurations taking turns "
          f"(targets: texture <= 1.5x, stage lights <= 1.3x the camera light)")
    print("| frame | median ms | x the untextured material's camera-light frame |")
    print("|---|---|---|")
    for name, ms, ratio in rows:
        print(f"| {name} | {ms:.1f} | {ratio:.2f}x |")
    full = looks.pyramid_bytes(2048, 2048, 3)
    kept = looks.pyramid_bytes(1024, 1024, 3)
    print(f"# texture memory: one 2048^2 RGB texture with its mip levels {full / 2**20:.1f} MiB (half floats); "
          f"50 of them {50 * full / 2**30:.2f} GiB, over the default budget of "
          f"{looks.DEFAULT_TEXTURE_BUDGET / 2**30:.0f} GiB, so each is kept at 1024^2: "
          f"{50 * kept / 2**20:.0f} MiB in all; load average {os.getloadavg()[0]:.2f}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer repetitions, 512x512 only")
    ap.add_argument("--json", help="also write the results here")
    ap.add_argument("--rounds", type=int, default=3,
                    help="processes per renderer and row, taking turns with the other renderer (default 3)")
    ap.add_argument("--pairs", type=int, default=None,
                    help="frames per renderer of the paired run of each row, the noise guard (default: 30 with "
                         "--quick, else 60)")
    ap.add_argument("--looks", action="store_true",
                    help="only the materials and lights rows (textured vs untextured, stage lights vs camera light)")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--workload", help=argparse.SUPPRESS)
    ap.add_argument("--renderer", help=argparse.SUPPRESS)
    ap.add_argument("--size", type=int, nargs=2, help=argparse.SUPPRESS)
    ap.add_argument("--reps", type=int, default=5, help=argparse.SUPPRESS)
    ap.add_argument("--cache", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        return child(args)
    cache = Path(tempfile.gettempdir()) / "hierusd-bench-meshes"
    cache.mkdir(exist_ok=True)
    if args.looks:
        print_looks(cache)
        return 0
    sizes = SIZES[:1] if args.quick else SIZES
    reps = 3 if args.quick else 9
    args.pairs = args.pairs or (30 if args.quick else 60)
    load0 = os.getloadavg()
    rows, results = [], []
    print(f"# cores: {os.cpu_count()}, load average at start: {load0[0]:.2f} {load0[1]:.2f} {load0[2]:.2f}")
    for wl in WORKLOADS:
        for size in sizes:
            runs = {"hierusd": [], "llvmpipe": []}
            # the renderers take turns, a fresh process each time: both sample the same stretch of
            # this shared machine's time (its load comes in bursts of seconds)
            for _ in range(args.rounds):
                for r in runs:
                    cmd = [sys.executable, __file__, "--child", "--workload", wl, "--renderer", r,
                           "--size", str(size[0]), str(size[1]), "--reps", str(reps), "--cache", str(cache)]
                    p = subprocess.run(cmd, capture_output=True, text=True)
                    if p.returncode != 0:
                        runs[r].append({"error": (p.stderr.strip().splitlines() or ["?"])[-1]})
                    else:
                        runs[r].append(json.loads(p.stdout.strip().splitlines()[-1]))
            res = {r: _pooled(got) for r, got in runs.items()}
            # the noise guard: both renderers in one more process, frame for frame in turns
            cmd = [sys.executable, __file__, "--child", "--workload", wl, "--renderer", "paired",
                   "--size", str(size[0]), str(size[1]), "--reps", str(args.pairs), "--cache", str(cache)]
            p = subprocess.run(cmd, capture_output=True, text=True)
            paired = json.loads(p.stdout.strip().splitlines()[-1]) if p.returncode == 0 else \
                {"error": (p.stderr.strip().splitlines() or ["?"])[-1]}
            load = os.getloadavg()[0]
            results.append({"workload": wl, "size": f"{size[0]}x{size[1]}", "load1": load, **res, "paired": paired})
            h, l = res["hierusd"], res["llvmpipe"]
            if "error" in h or "error" in l:
                rows.append((wl, f"{size[0]}x{size[1]}", h.get("error", ""), l.get("error", "")))
                continue
            pr = "n/a" if "error" in paired else f"{paired['ratio']:.2f}x ({paired['ratio_q1']:.2f}x)"
            rows.append((wl, f"{size[0]}x{size[1]}", f"{h['triangles']:,}",
                         f"{h['median_ms']:.1f}", f"{l['median_ms']:.1f}", f"{l['median_ms'] / h['median_ms']:.2f}x", pr,
                         f"{h['min_ms']:.1f}", f"{l['min_ms']:.1f}", f"{l['min_ms'] / h['min_ms']:.2f}x",
                         f"{h['cpu_ms']:.1f}", f"{l['cpu_ms']:.1f}", f"{l['cpu_ms'] / h['cpu_ms']:.2f}x",
                         f"{h['first_ms']:.0f}", f"{l['first_ms']:.0f}", f"{h['peak_mb']:.0f}", f"{l['peak_mb']:.0f}",
                         f"{h['coverage']:.3f}/{l['coverage']:.3f}", f"{load:.2f}"))
    peer = next((r["llvmpipe"].get("renderer") for r in results if "renderer" in r["llvmpipe"]), "unavailable")
    print(f"# peer: {peer}")
    head = ("workload", "size", "triangles", "hierusd ms", "llvmpipe ms", "speed-up", "speed-up paired (q1)",
            "hierusd min",
            "llvmpipe min", "speed-up (min)", "hierusd CPU ms", "llvmpipe CPU ms", "speed-up (CPU)",
            "hierusd 1st ms", "llvmpipe 1st ms", "hierusd MB", "llvmpipe MB", "coverage h/l", "load 1 min")
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for r in rows:
        print("| " + " | ".join(r) + " |")
    ok = [r for r in results if "error" not in r["hierusd"] and "error" not in r["llvmpipe"]]
    for key, what in (("median_ms", "median wall"), ("cpu_ms", "median CPU"), ("paired", "paired frames")):
        if key == "paired":
            met = [r for r in ok if "error" not in r["paired"] and r["paired"]["ratio"] >= TARGET]
        else:
            met = [r for r in ok if r["llvmpipe"][key] >= TARGET * r["hierusd"][key]]
        print(f"# {TARGET}x target by {what} time: {len(met)}/{len(ok)} workloads"
              + (f" (missed: {', '.join(r['workload'] + ' ' + r['size'] for r in ok if r not in met)})"
                 if len(met) < len(ok) else ""))
    warm = [start_to_png(None) for _ in range(3)]
    with tempfile.TemporaryDirectory() as d:
        cold = start_to_png(d)
    load1 = os.getloadavg()
    print(f"\nprocess start -> written 512x512 PNG (hierusd render samples/stages/gprims.usda): warm JIT cache "
          f"{statistics.median(warm):.2f} s (median of 3), cold (empty NUMBA_CACHE_DIR, compiling) {cold:.2f} s")
    print(f"# load average at end: {load1[0]:.2f} {load1[1]:.2f} {load1[2]:.2f}")
    print_looks(cache)
    if args.json:
        Path(args.json).write_text(json.dumps({"results": results, "start_to_png_warm_s": warm,
                                               "start_to_png_cold_s": cold, "load": [load0, load1]}, indent=1))


if __name__ == "__main__":
    sys.exit(main())
