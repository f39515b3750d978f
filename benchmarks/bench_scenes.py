"""Scene synthesis speed: seconds per synthesised scene (three conditions) and the share
spent in physics, rendering and file writing, next to the target (a 100-scene set, 300
rendered scenes, in under 5 minutes on two cores with the ``fast`` preset).

    python benchmarks/bench_scenes.py [--scenes 12] [--quality fast]

One process writes ``--scenes`` scenes to a temporary folder; medians over scenes. The
projection assumes two workers scale linearly (each scene is independent).
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time

import pfmf.sim.gl  # noqa: F401

TARGET_S = 300.0
"""Target wall time of a 100-scene set on two cores, seconds."""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", type=int, default=12)
    ap.add_argument("--quality", default="fast")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()

    from pfmf.experiments.scene_set import SceneSetWriter
    from pfmf.scenes.catalogue import OBJECT_NAMES
    from pfmf.scenes.conditions import CONDITIONS
    from pfmf.scenes.viewpoints import VIEWPOINT_NAMES

    load0 = os.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix="pfmf_bench_scenes_") as out:
        t = time.perf_counter()
        writer = SceneSetWriter(out, args.seed, args.quality, OBJECT_NAMES, VIEWPOINT_NAMES,
                                CONDITIONS)
        setup = time.perf_counter() - t
        stats = []
        for i in range(args.scenes):
            t, c = time.perf_counter(), time.process_time()
            s = writer.write_scene(i)
            s["total"] = time.perf_counter() - t
            s["cpu"] = time.process_time() - c
            stats.append(s)
    med = {k: statistics.median(s[k] for s in stats)
           for k in ("total", "cpu", "physics", "render", "write", "attempts")}
    tot = {k: sum(s[k] for s in stats) for k in ("total", "physics", "render", "write")}
    projected = setup + 100 * tot["total"] / len(stats) / 2.0
    print(f"scene synthesis, {args.scenes} scenes x {len(CONDITIONS)} conditions, "
          f"quality={args.quality}, one process; load average before/after "
          f"{load0:.1f}/{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    print(f"  per-process setup (catalogue, room)      {setup:6.2f} s")
    print(f"  seconds per scene (3 conditions), median {med['total']:6.2f} s "
          f"(mean {tot['total'] / len(stats):.2f} s)")
    print(f"  CPU seconds per scene (all threads), med {med['cpu']:6.2f} s")
    print(f"  placement attempts per scene, median     {med['attempts']:6.1f}")
    for k in ("physics", "render", "write"):
        print(f"  {k:<8} share {100 * tot[k] / tot['total']:5.1f} %   median {med[k]:.3f} s")
    print(f"  projected 100-scene set on 2 cores       {projected:6.1f} s   "
          f"target {TARGET_S:.0f} s   ratio {projected / TARGET_S:.2f}")


if __name__ == "__main__":
    main()
