"""Milliseconds per SensorRig frame against the bare ``mujoco.Renderer`` calls it needs.

    python benchmarks/bench_rig.py [--room living|calibration] [--quality fast|quality]
                                   [--repeats 15] [--cores 1]

The bare calls are the rig's render passes made with plain ``mujoco.Renderer`` on the same
scene and sizes: left CCD colour and segmentation, right CCD colour (640 x 480), TOF depth
and segmentation (176 x 144); the three colour and depth renders alone are timed too.
Pinned to ``--cores`` CPUs (llvmpipe and OpenCV limited to as many threads). Prints the
medians side by side with their ratio (target <= 1.3) and the rig's frames per second
(target >= 10 for ``fast`` on one core).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path


def _pin(cores: int) -> None:
    cpus = sorted(os.sched_getaffinity(0))[:cores]
    os.sched_setaffinity(0, cpus)
    os.environ["LP_NUM_THREADS"] = str(cores)  # Mesa llvmpipe render threads
    os.environ["OMP_NUM_THREADS"] = str(cores)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--room", choices=("living", "calibration"), default="living")
    p.add_argument("--quality", choices=("fast", "quality"), default="fast")
    p.add_argument("--repeats", type=int, default=15)
    p.add_argument("--cores", type=int, default=1)
    args = p.parse_args(argv)
    _pin(args.cores)
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

    import pfmf.sim  # noqa: F401, I001  (chooses the offscreen backend before mujoco loads)
    import cv2
    import mujoco
    import numpy as np

    from pfmf.sim.rig import RigConfig, SensorRig
    from pfmf.sim.world import build_world

    cv2.setNumThreads(args.cores)
    if args.room == "living":
        from pfmf.scenes.room import living_room
        from pfmf.scenes.viewpoints import VIEWPOINTS

        desc, T = living_room(), VIEWPOINTS[0].T_world_rig
    else:
        from pfmf.scenes.calibration_room import calibration_room, calibration_viewpoints

        desc, T = calibration_room(), calibration_viewpoints()[0][1]
    cfg = RigConfig()
    world = build_world(desc, rig=cfg, T_world_rig=T, quality=args.quality)
    rig = SensorRig(world)
    m, d = world.model, world.data
    ccd = mujoco.Renderer(m, cfg.ccd.height, cfg.ccd.width)
    tof = mujoco.Renderer(m, cfg.tof.height, cfg.tof.width)

    def colour_depth() -> None:
        ccd.update_scene(d, camera="ccd_left")
        ccd.render()
        ccd.update_scene(d, camera="ccd_right")
        ccd.render()
        tof.update_scene(d, camera="tof")
        tof.enable_depth_rendering()
        tof.render()
        tof.disable_depth_rendering()

    def bare() -> None:
        colour_depth()
        for r, cam in ((ccd, "ccd_left"), (tof, "tof")):
            r.update_scene(d, camera=cam)
            r.enable_segmentation_rendering()
            r.render()
            r.disable_segmentation_rendering()

    rng = np.random.default_rng(0)
    holder = {}

    def ideal() -> None:
        holder["ideal"] = rig.render_ideal()

    def sense() -> None:
        rig.sense(holder["ideal"], rng=rng)

    def full() -> None:
        rig.capture(rng)

    fns = {"bare renders": bare, "colour + depth": colour_depth, "rig ideal": ideal,
           "rig sensor models": sense, "rig frame": full}
    for f in fns.values():  # warm up
        f()
    wall = {k: [] for k in fns}
    cpu = {k: [] for k in fns}
    for _ in range(args.repeats):  # interleaved, so load changes hit all alike
        for k, f in fns.items():
            t0, c0 = time.perf_counter(), time.process_time()
            f()
            wall[k].append((time.perf_counter() - t0) * 1000.0)
            cpu[k].append((time.process_time() - c0) * 1000.0)
    med = {k: float(np.median(v)) for k, v in wall.items()}
    medc = {k: float(np.median(v)) for k, v in cpu.items()}
    load = os.getloadavg()[0]
    print(f"room={args.room} quality={args.quality} cores={args.cores} "
          f"repeats={args.repeats} load={load:.1f} (medians; CPU time counts this "
          f"process's threads only, so it is the figure to trust on a shared machine)")
    print(f"  {'':<20s} {'wall ms':>9s} {'CPU ms':>9s}")
    for k in fns:
        print(f"  {k:<20s} {med[k]:9.1f} {medc[k]:9.1f}")
    for what, m in (("wall", med), ("CPU", medc)):
        ratio = m["rig frame"] / m["bare renders"]
        ratio3 = m["rig frame"] / m["colour + depth"]
        fps = 1000.0 / m["rig frame"]
        print(f"{what:>4s}: rig frame / bare renders = {ratio:.2f}x (target <= 1.3), "
              f"/ colour + depth renders alone = {ratio3:.2f}x; "
              f"{fps:.1f} rig frames/s (target >= 10 for fast on one core)")
    rig.close()
    ccd.close()
    tof.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
