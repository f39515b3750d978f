"""``SceneSpec``: everything that makes one synthesised scene, as plain JSON.

A spec holds the seed and index it was drawn from, the base viewpoint, each target's
settled pose and the lighting of each condition. ``world_desc()`` rebuilds the identical
world from it (the living room plus the targets at their settled poses), with no physics.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, replace

import numpy as np

from detector.errors import FileFormatError, InputError
from scenes.conditions import CONDITIONS, check_condition
from scenes.description import WorldDesc
from scenes.fileio import atomic_write_json, read_json
from scenes.viewpoints import Viewpoint, get_viewpoint

SPEC_VERSION = 1
"""Version of the spec file format."""


@dataclass(frozen=True)
class TargetPose:
    """One target object at its settled pose."""

    name: str
    """Catalogue object name."""
    instance: int
    """Ground-truth instance id (> 0, unique in the scene)."""
    pos: tuple[float, float, float]
    """Body position in the world, metres."""
    quat: tuple[float, float, float, float]
    """Body orientation (w, x, y, z), unit norm."""

    def to_dict(self) -> dict:
        return {"name": self.name, "instance": self.instance, "pos": list(self.pos),
                "quat": list(self.quat)}


@dataclass(frozen=True)
class SceneSpec:
    """One synthesised scene (the same placement in every condition)."""

    seed: int
    """Seed of the scene set."""
    index: int
    """Index of the scene in the set (0-based)."""
    viewpoint: str
    """Name of the base viewpoint (``scenes.viewpoints``)."""
    targets: tuple[TargetPose, ...]
    """The target objects at their settled poses."""
    lighting: dict
    """Condition -> lighting as plain data (``sim.lighting.Lighting.to_dict``)."""

    def __post_init__(self):
        get_viewpoint(self.viewpoint)
        for c in self.lighting:
            check_condition(c)
        ids = [t.instance for t in self.targets]
        if len(set(ids)) != len(ids) or any(i <= 0 for i in ids):
            raise InputError(f"target instance ids must be unique and > 0, got {ids}")

    @property
    def view(self) -> Viewpoint:
        """The base viewpoint."""
        return get_viewpoint(self.viewpoint)

    def to_dict(self) -> dict:
        """Plain JSON-able data (``from_dict`` inverts it exactly)."""
        return {
            "version": SPEC_VERSION,
            "seed": self.seed,
            "index": self.index,
            "viewpoint": self.viewpoint,
            "targets": [t.to_dict() for t in self.targets],
            "lighting": {c: self.lighting[c] for c in CONDITIONS if c in self.lighting},
        }

    @staticmethod
    def from_dict(d: dict, *, source: str = "spec") -> SceneSpec:
        """A spec from ``to_dict`` data; a missing or malformed field raises
        FileFormatError naming ``source`` and the field; an unknown object, viewpoint or
        condition raises UnknownNameError listing the valid ones."""
        from detector.errors import UnknownNameError
        from scenes.catalogue import OBJECT_NAMES

        def need(obj, key, where):
            if not isinstance(obj, dict) or key not in obj:
                raise FileFormatError(source, "missing field", field=f"{where}{key}")
            return obj[key]

        for key in ("version", "seed", "index", "viewpoint", "targets", "lighting"):
            need(d, key, "")
        if d["version"] != SPEC_VERSION:
            raise FileFormatError(source, f"unsupported version {d['version']!r} "
                                  f"(this reader knows {SPEC_VERSION})", field="version")
        targets = []
        if not isinstance(d["targets"], list):
            raise FileFormatError(source, "must be a list", field="targets")
        for i, t in enumerate(d["targets"]):
            where = f"targets[{i}]."
            name = need(t, "name", where)
            if name not in OBJECT_NAMES:
                raise UnknownNameError("object", name, OBJECT_NAMES)
            raw = [need(t, k, where) for k in ("pos", "quat", "instance")]
            try:
                pos = tuple(float(v) for v in raw[0])
                quat = tuple(float(v) for v in raw[1])
                inst = int(raw[2])
            except (TypeError, ValueError):
                raise FileFormatError(source, "not numbers", field=f"{where}pos/quat/instance") from None
            if len(pos) != 3 or len(quat) != 4 or not np.all(np.isfinite(pos + quat)):
                raise FileFormatError(source, "pos needs 3 and quat 4 finite numbers",
                                      field=f"{where}pos/quat")
            targets.append(TargetPose(name, inst, pos, quat))
        lighting = need(d, "lighting", "")
        if not isinstance(lighting, dict):
            raise FileFormatError(source, "must be an object", field="lighting")
        for c in CONDITIONS:
            need(lighting, c, "lighting.")
        try:
            return SceneSpec(seed=int(d["seed"]), index=int(d["index"]),
                             viewpoint=str(d["viewpoint"]), targets=tuple(targets),
                             lighting={c: lighting[c] for c in lighting})
        except (TypeError, ValueError) as exc:
            if isinstance(exc, InputError):
                raise
            raise FileFormatError(source, f"malformed value ({exc})") from None

    def world_desc(self) -> WorldDesc:
        """The living room with the targets at their poses (fixed order of instances)."""
        from scenes.catalogue import get_object
        from scenes.room import living_room

        return compose_world(living_room(), [(get_object(t.name), t.instance, t.pos, t.quat)
                                             for t in self.targets],
                             name=f"scene_{self.seed}_{self.index:03d}")

    def lighting_of(self, condition: str):
        """The ``sim.lighting.Lighting`` of ``condition``."""
        from sim.lighting import Lighting

        check_condition(condition)
        if condition not in self.lighting:
            raise FileFormatError("spec", "missing field", field=f"lighting.{condition}")
        return Lighting.from_dict(self.lighting[condition])


def compose_world(room: WorldDesc, targets, *, name: str) -> WorldDesc:
    """``room`` with ``targets`` — (ObjectAsset, instance, pos, quat) tuples — added.
    Geom names repeated within one object get a ``#k`` suffix, so that every geom name
    is unique in the world."""
    parts = []
    for obj, inst, pos, quat in targets:
        frag = obj.world_fragment(inst, pos, quat)
        (body,) = frag.bodies
        seen: dict[str, int] = {}
        geoms = []
        for g in body.geoms:
            k = seen.get(g.name, 0)
            seen[g.name] = k + 1
            geoms.append(g if k == 0 else replace(g, name=f"{g.name}#{k}"))
        parts.append(replace(frag, bodies=(replace(body, geoms=tuple(geoms)),)))
    return room.merged(*parts, name=name)


def save_spec(path: str | os.PathLike, spec: SceneSpec) -> None:
    """Write ``spec`` as JSON, atomically."""
    atomic_write_json(path, spec.to_dict())


def load_spec(path: str | os.PathLike) -> SceneSpec:
    """Read a spec file (errors name the file and the field)."""
    return SceneSpec.from_dict(read_json(path), source=str(path))
