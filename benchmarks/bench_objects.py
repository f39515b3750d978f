"""Catalogue cost per object: build time against its 1 s budget, MuJoCo compile time, and
physics cost of its collision pieces against a single bounding box.

    python benchmarks/bench_objects.py [--repeats 5] [--steps 500] [--cores 1]

For each of the 18 objects: the median time of ``get_object`` (budget 1000 ms), the median
time to compile its world fragment on a floor with ``sim.world.build_world``, and the median
time of one physics step while the object, dropped lying on its side, tumbles and settles,
next to the same drop of one box of the object's size and mass (the cheapest stand-in),
with their ratio.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path


def _pin(cores: int) -> None:
    cpus = sorted(os.sched_getaffinity(0))[:cores]
    os.sched_setaffinity(0, cpus)
    os.environ["OMP_NUM_THREADS"] = str(cores)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--steps", type=int, default=500)
    p.add_argument("--cores", type=int, default=1)
    args = p.parse_args(argv)
    _pin(args.cores)
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

    import pfmf.sim  # noqa: F401, I001  (chooses the offscreen backend before mujoco loads)
    import mujoco
    import numpy as np

    from pfmf.scenes.catalogue import OBJECT_NAMES, get_object
    from pfmf.scenes.description import BodyDesc, GeomDesc, LampDesc, WorldDesc
    from pfmf.sim.rig import RigConfig
    from pfmf.sim.world import build_world

    rig = RigConfig()
    floor = BodyDesc(name="floor", geoms=(GeomDesc(name="floor", type="plane",
                                                   size=(2.0, 2.0, 0.1)),))
    base = WorldDesc(name="bench", bodies=(floor,),
                     lamps=(LampDesc(name="sun", pos=(0, 0, 3), directional=True),))
    side = (np.cos(np.pi / 4), np.sin(np.pi / 4), 0.0, 0.0)  # lying on its side

    def step_us(world, body: str, height: float) -> float:
        m, d = world.model, world.data
        times = []
        for _ in range(args.repeats):
            world.set_body_pose(body, (0.0, 0.0, height), side)
            t0 = time.perf_counter()
            for _ in range(args.steps):
                mujoco.mj_step(m, d)
            times.append((time.perf_counter() - t0) / args.steps * 1e6)
        return statistics.median(times)

    print(f"{'object':<15} {'build ms':>8} {'/budget':>7} {'compile ms':>10} "
          f"{'step us':>8} {'box us':>7} {'ratio':>6}  pieces")
    build_all, ratio_all = [], []
    for name in OBJECT_NAMES:
        builds = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            a = get_object(name)
            builds.append(1000 * (time.perf_counter() - t0))
        height = 0.02 + 0.5 * float(np.linalg.norm(a.size_m))
        desc = base.merged(a.world_fragment(1, (0.0, 0.0, height)))
        compiles = []
        for _ in range(max(args.repeats // 2, 1)):
            t0 = time.perf_counter()
            world = build_world(desc, rig=rig, T_world_rig=np.eye(4))
            compiles.append(1000 * (time.perf_counter() - t0))
        us = step_us(world, f"{name}_1", height)
        box = BodyDesc(name="box_1", free=True, instance=1, pos=(0.0, 0.0, height), geoms=(
            GeomDesc(name="box", type="box", size=tuple(0.5 * float(s) for s in a.size_m),
                     density=a.mass_kg / float(np.prod(a.size_m))),))
        box_world = build_world(base.merged(WorldDesc(name="b", bodies=(box,), lamps=())),
                                rig=rig, T_world_rig=np.eye(4))
        box_us = step_us(box_world, "box_1", height)
        n_col = sum(not g.visual for g in a.geoms)
        b = statistics.median(builds)
        build_all.append(b)
        ratio_all.append(us / box_us)
        print(f"{name:<15} {b:8.1f} {b / 1000:7.3f} {statistics.median(compiles):10.1f} "
              f"{us:8.1f} {box_us:7.1f} {us / box_us:6.2f}  {n_col}")
    print(f"{'median':<15} {statistics.median(build_all):8.1f} "
          f"{statistics.median(build_all) / 1000:7.3f} {'':>10} {'':>8} {'':>7} "
          f"{statistics.median(ratio_all):6.2f}")
    print(f"slowest build {max(build_all):.1f} ms (budget 1000 ms per object)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
