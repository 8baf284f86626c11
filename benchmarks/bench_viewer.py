"""Viewer benchmark (issue 8): headless frames of a height field that changes every
frame, lit by hfao every frame, drawn at 1280x720.

    python benchmarks/bench_viewer.py [--sizes 1024 4096] [--directions 64]
                                      [--frames 200] [--backend cuda] [--out DIR]
                                      [--mesh 1024 512]

Each frame: travelling waves added to the shipped LiDAR tile (mirrored to the size),
AO (D directions) and the sun's soft shadow from hfao, upload (CUDA-GL interop on
the GPU) and drawing through EGL, with no wait between phases (one frame's drawing
overlaps the next one's lighting); each phase timed by the GPU's own clocks (CUDA
events, OpenGL timer queries), frames start to start; frames/s after one warm-up
frame. --mesh draws with each of the given mesh sizes (most quads along the longer
side; the lighting is computed at the field's full resolution whatever the mesh).
Prints Markdown; --out also writes JSON.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from hfao.viewer import ViewState, render_offscreen

sys.path.insert(0, str(Path(__file__).parent))
from bench_cpu import lidar  # noqa: E402  (the shipped tile, mirror-tiled)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--sizes", type=int, nargs="+", default=[1024, 4096])
    p.add_argument("--directions", type=int, default=64)
    p.add_argument("--frames", type=int, default=200)
    p.add_argument("--backend", default="cuda")
    p.add_argument("--quantity", default="ao")
    p.add_argument("--size", default="1280x720")
    p.add_argument("--mesh", type=int, nargs="+", default=[1024])
    p.add_argument("--out", type=Path)
    args = p.parse_args(argv)
    width, height = (int(v) for v in args.size.split("x"))
    rows = []
    for n, mesh in ((n, m) for n in args.sizes for m in args.mesh):
        state = ViewState(quantity=args.quantity, directions=args.directions, animate=True,
                          overlay=False)  # fmt: skip
        frames = args.frames if n <= 2048 else max(args.frames // 4, 10)
        viewer = render_offscreen(lidar(n), frames=frames, size=(width, height),
                                  backend=args.backend, state=state, mesh_cells=mesh)  # fmt: skip
        stats = viewer.stats()
        viewer.release()
        rows.append(stats)
    print(
        f"GL renderer: {rows[0]['gl_renderer']}; {args.quantity} + soft sun shadow, "
        f"{args.directions} directions, {width}x{height}, field changing every frame\n"
    )
    print("| field | mesh | triangles | backend | interop | frames | frames/s | heights ms "
          "| lighting ms | upload ms | draw ms | frame ms |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for s in rows:
        m = s["ms_median"]
        print(f"| {s['field'][0]}² | {s['mesh_cells']} | {s['triangles']} | {s['backend']} "
              f"| {'yes' if s['interop'] else 'no'} "
              f"| {s['frames']} | {s['fps']:.1f} | {m['heights']:.3f} | {m['lighting']:.2f} "
              f"| {m['upload']:.3f} | {m['draw']:.3f} | {m['frame']:.2f} |")  # fmt: skip
    if args.out:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "bench_viewer.json").write_text(json.dumps(rows, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
