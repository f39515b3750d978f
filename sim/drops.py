"""Settling a placement's drops in the room: the physics behind scene synthesis.

``scenes.synthesis`` draws placements and asks a settler for each; ``DropSettler`` compiles
the room with the targets and clutter, drops the targets with ``sim.physics.settle_drops``
and casts sight lines from the placement's viewpoint (``sim.physics.ray_visible``).
"""

from __future__ import annotations

import numpy as np
from pfmf.scenes.spec import compose_world
from pfmf.scenes.synthesis import SettleOutcome
from pfmf.sim.physics import SettleConfig, SettleResult, ray_visible, settle_drops
from pfmf.sim.world import build_world


class DropSettler:
    """Settles the drops of placements in the room: ``settler(placement) ->
    scenes.synthesis.SettleOutcome`` (compiles room + targets, drops, settles, and casts
    sight lines from the reference CCD of the placement's viewpoint)."""

    def __init__(self, room, rig, *, viewpoints: dict[str, np.ndarray], objects: dict,
                 config: SettleConfig = SettleConfig()):  # noqa: B008  (frozen)
        """``room``: the room WorldDesc; ``rig``: ``sim.rig.RigConfig``; ``viewpoints``:
        name -> (4, 4) T_world_rig; ``objects``: name -> ``scenes.catalogue.ObjectAsset``."""
        self.room = room
        self.rig = rig
        self.viewpoints = viewpoints
        self.objects = objects
        self.config = config
        self.last_result: SettleResult | None = None

    def __call__(self, placement):
        drops = placement.drops
        desc = compose_world(self.room, [(self.objects[d.name], d.instance, d.pos, d.quat)
                                         for d in placement.targets],
                             clutter=[(d.name, d.pos, d.quat) for d in placement.clutter],
                             name="settling")
        T_world_rig = self.viewpoints[placement.viewpoint]
        world = build_world(desc, rig=self.rig, T_world_rig=T_world_rig, quality="fast")
        res = settle_drops(world, drops, config=self.config)
        self.last_result = res
        if not res.ok:
            return SettleOutcome(False, res.reason, res.poses, {}, culprit=res.culprit)
        eye = world.T_world_cam("ccd_left")[:3, 3]
        visible = {d.body: ray_visible(world.model, world.data, d.body, eye)
                   for d in placement.targets}
        return SettleOutcome(True, "", res.poses, visible)
