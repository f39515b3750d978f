"""``SceneSpec``: everything that makes one synthesised scene, as plain JSON.

A spec holds the seed and index it was drawn from, the base viewpoint, each target's
settled pose and the lighting of each condition. ``world_desc()`` rebuilds the identical
world from it (the living room plus the targets at their settled poses), with no physics.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, replace

import numpy as np
from pfmf.scenes.conditions import CONDITIONS, check_condition
from pfmf.scenes.description import WorldDesc
from pfmf.scenes.lighting import Lighting
from pfmf.scenes.viewpoints import Viewpoint, get_viewpoint

from pfmf.errors import FileFormatError, InputError
from pfmf.fileio import atomic_write_json, read_json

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
class ClutterPose:
    """One loose room item (``scenes.placement.CLUTTER``) at its settled pose."""

    kind: str
    """Clutter kind."""
    pos: tuple[float, float, float]
    """Body position in the world, metres."""
    quat: tuple[float, float, float, float]
    """Body orientation (w, x, y, z), unit norm."""

    def to_dict(self) -> dict:
        return {"kind": self.kind, "pos": list(self.pos), "quat": list(self.quat)}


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
    """Condition -> lighting as plain data (``scenes.lighting.Lighting.to_dict``)."""
    clutter: tuple[ClutterPose, ...] = ()
    """Loose room items (not ground truth) at their settled poses."""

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
            "clutter": [c.to_dict() for c in self.clutter],
            "lighting": {c: self.lighting[c] for c in CONDITIONS if c in self.lighting},
        }

    @staticmethod
    def from_dict(d: dict, *, source: str = "spec") -> SceneSpec:
        """A spec from ``to_dict`` data; a missing or malformed field raises
        FileFormatError naming ``source`` and the field; an unknown object, viewpoint or
        condition raises UnknownNameError listing the valid ones."""
        from pfmf.scenes.catalogue import OBJECT_NAMES
        from pfmf.scenes.placement import CLUTTER

        from pfmf.errors import UnknownNameError

        def need(obj, key, where):
            if not isinstance(obj, dict) or key not in obj:
                raise FileFormatError(source, "missing field", field=f"{where}{key}")
            return obj[key]

        for key in ("version", "seed", "index", "viewpoint", "targets", "clutter", "lighting"):
            need(d, key, "")
        if d["version"] != SPEC_VERSION:
            raise FileFormatError(source, f"unsupported version {d['version']!r} "
                                  f"(this reader knows {SPEC_VERSION})", field="version")

        def pose(t, where):
            raw = [need(t, k, where) for k in ("pos", "quat")]
            try:
                pos, quat = tuple(float(v) for v in raw[0]), tuple(float(v) for v in raw[1])
            except (TypeError, ValueError):
                raise FileFormatError(source, "not numbers", field=f"{where}pos/quat") from None
            if len(pos) != 3 or len(quat) != 4 or not np.all(np.isfinite(pos + quat)):
                raise FileFormatError(source, "pos needs 3 and quat 4 finite numbers",
                                      field=f"{where}pos/quat")
            return pos, quat

        for key in ("targets", "clutter"):
            if not isinstance(d[key], list):
                raise FileFormatError(source, "must be a list", field=key)
        targets, clutter = [], []
        for i, t in enumerate(d["targets"]):
            where = f"targets[{i}]."
            name = need(t, "name", where)
            if name not in OBJECT_NAMES:
                raise UnknownNameError("object", name, OBJECT_NAMES)
            inst = need(t, "instance", where)
            if not isinstance(inst, int):
                raise FileFormatError(source, "not an integer", field=f"{where}instance")
            targets.append(TargetPose(name, inst, *pose(t, where)))
        for i, c in enumerate(d["clutter"]):
            where = f"clutter[{i}]."
            kind = need(c, "kind", where)
            if kind not in CLUTTER:
                raise UnknownNameError("clutter kind", kind, CLUTTER)
            clutter.append(ClutterPose(kind, *pose(c, where)))
        lighting = need(d, "lighting", "")
        if not isinstance(lighting, dict):
            raise FileFormatError(source, "must be an object", field="lighting")
        for c in CONDITIONS:
            need(lighting, c, "lighting.")
        try:
            return SceneSpec(seed=int(d["seed"]), index=int(d["index"]),
                             viewpoint=str(d["viewpoint"]), targets=tuple(targets),
                             lighting={c: lighting[c] for c in lighting},
                             clutter=tuple(clutter))
        except (TypeError, ValueError) as exc:
            if isinstance(exc, InputError):
                raise
            raise FileFormatError(source, f"malformed value ({exc})") from None

    def world_desc(self, objects=None, room: WorldDesc | None = None) -> WorldDesc:
        """The living room with the targets and clutter at their poses. ``objects``
        (name -> ``scenes.catalogue.ObjectAsset``) and ``room`` may be given to reuse
        ones already built (they are deterministic, so the world is the same)."""
        from pfmf.scenes.catalogue import get_object
        from pfmf.scenes.room import living_room

        objects = objects or {}
        assets = [(objects[t.name] if t.name in objects else get_object(t.name), t.instance,
                   t.pos, t.quat) for t in self.targets]
        return compose_world(room or living_room(), assets,
                             clutter=[(c.kind, c.pos, c.quat) for c in self.clutter],
                             name=f"scene_{self.seed}_{self.index:03d}")

    def lighting_of(self, condition: str) -> Lighting:
        """The ``scenes.lighting.Lighting`` of ``condition``."""
        check_condition(condition)
        if condition not in self.lighting:
            raise FileFormatError("spec", "missing field", field=f"lighting.{condition}")
        return Lighting.from_dict(self.lighting[condition])


def compose_world(room: WorldDesc, targets, *, clutter=(), name: str) -> WorldDesc:
    """``room`` with ``targets`` — (ObjectAsset, instance, pos, quat) tuples — and
    ``clutter`` items — (kind, pos, quat) — added. Geom names repeated within one object
    get a ``#k`` suffix, so that every geom name is unique in the world."""
    from pfmf.scenes.placement import clutter_body

    rgba = {m.name: m.rgba for m in room.materials}
    parts = [WorldDesc("clutter", bodies=tuple(clutter_body(k, p, q, rgba)
                                               for k, p, q in clutter), lamps=())]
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
