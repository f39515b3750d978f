"""The 18 target objects: procedural meshes, textures and materials, and their bodies.

``get_object(name)`` builds one object from its family module in ``scenes.objects``
(deterministic: procedural noise is seeded from the name). The body frame has its origin at
the centre of the object's bounding box, z up when the object stands; ``rest_height_m`` is
the z of its lowest point, so it rests on a surface at height h when placed at
z = h - rest_height_m. ``world_fragment(instance, pos, quat)`` gives a WorldDesc with one free
body ``f"{name}_{instance}"`` whose asset names are all prefixed ``f"{name}_{instance}."``,
so several instances of one object can share a world.
"""

from __future__ import annotations

import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np
from pfmf.scenes.description import (
    BodyDesc,
    GeomDesc,
    MaterialDesc,
    MeshAsset,
    TextureAsset,
    WorldDesc,
)
from pfmf.scenes.meshes import signed_volume
from pfmf.scenes.objects import boxes, containers, toys, vessels
from pfmf.scenes.objects.common import Design, volume

from pfmf.errors import InputError, UnknownNameError

OBJECT_NAMES: tuple[str, ...] = (
    "yellow_plush", "white_dish", "white_cup", "coffee_mug", "plastic_bottle", "soda_can",
    "cereal_box", "tea_box", "book", "bowl", "teapot", "toy_car", "ball", "tv_remote",
    "tissue_box", "shampoo_bottle", "rubber_duck", "flower_vase",
)

_BUILDERS: dict[str, Callable[[np.random.Generator], Design]] = {
    "yellow_plush": toys.yellow_plush, "white_dish": containers.white_dish,
    "white_cup": containers.white_cup, "coffee_mug": containers.coffee_mug,
    "plastic_bottle": vessels.plastic_bottle, "soda_can": vessels.soda_can,
    "cereal_box": boxes.cereal_box, "tea_box": boxes.tea_box, "book": boxes.book,
    "bowl": containers.bowl, "teapot": containers.teapot, "toy_car": toys.toy_car,
    "ball": toys.ball, "tv_remote": boxes.tv_remote, "tissue_box": boxes.tissue_box,
    "shampoo_bottle": vessels.shampoo_bottle, "rubber_duck": toys.rubber_duck,
    "flower_vase": vessels.flower_vase,
}


@dataclass(frozen=True, eq=False)
class ObjectAsset:
    """One catalogue object, ready to be put into worlds (names prefixed ``f"{name}."``)."""

    name: str
    """Catalogue name (one of OBJECT_NAMES)."""
    tags: tuple[str, ...]
    """Category tags: textureless, white, colourful, textured, dark, plush,
    similar_colour_pair:<other>, concave."""
    size_m: np.ndarray
    """(3,) bounding-box extents in the body frame (x, y, z; z up when standing), metres."""
    rest_height_m: float
    """z of the lowest point in the body frame (negative: the origin is the box centre), m."""
    meshes: tuple[MeshAsset, ...]
    """Visual meshes (body frame), names ``f"{name}.{part}"``."""
    textures: tuple[TextureAsset, ...]
    """Textures, names ``f"{name}.{texture}"``."""
    materials: tuple[MaterialDesc, ...]
    """Materials, names ``f"{name}.{material}"``."""
    geoms: tuple[GeomDesc, ...]
    """Visual mesh geoms (not colliding, no mass) then hidden collision pieces (with mass)."""
    mass_kg: float
    """Mass, kg."""

    @property
    def vertex_count(self) -> int:
        """Vertices of all visual meshes."""
        return int(sum(len(m.vertices) for m in self.meshes))

    def body(self, instance: int, pos: Sequence[float] = (0.0, 0.0, 0.0),
             quat: Sequence[float] = (1.0, 0.0, 0.0, 0.0)) -> BodyDesc:
        """Free body ``f"{name}_{instance}"`` at ``pos`` (m) and ``quat`` (w, x, y, z)."""
        if int(instance) < 1:
            raise InputError(f"instance id of {self.name} must be >= 1, got {instance}")
        pre = self._prefix(instance)
        geoms = tuple(replace(g, name=pre + _local(g.name, self.name),
                              mesh=None if g.mesh is None else pre + _local(g.mesh, self.name),
                              material=None if g.material is None
                              else pre + _local(g.material, self.name)) for g in self.geoms)
        return BodyDesc(name=f"{self.name}_{int(instance)}", geoms=geoms,
                        pos=tuple(float(p) for p in pos), quat=tuple(float(q) for q in quat),
                        free=True, instance=int(instance), object_name=self.name)

    def world_fragment(self, instance: int, pos: Sequence[float] = (0.0, 0.0, 0.0),
                       quat: Sequence[float] = (1.0, 0.0, 0.0, 0.0)) -> WorldDesc:
        """A WorldDesc holding just this object's body and its (prefixed) assets."""
        pre = self._prefix(instance)
        body = self.body(instance, pos, quat)
        return WorldDesc(
            name=body.name, bodies=(body,), lamps=(),
            meshes=tuple(replace(m, name=pre + _local(m.name, self.name)) for m in self.meshes),
            textures=tuple(replace(t, name=pre + _local(t.name, self.name))
                           for t in self.textures),
            materials=tuple(replace(m, name=pre + _local(m.name, self.name),
                                    texture=None if m.texture is None
                                    else pre + _local(m.texture, self.name))
                            for m in self.materials),
            extent=float(np.linalg.norm(self.size_m)) + 1.0,
        )

    def to_dict(self) -> dict:
        """Plain-JSON summary (for ``pfmf objects --json``)."""
        return {
            "name": self.name,
            "tags": list(self.tags),
            "size_m": [round(float(s), 4) for s in self.size_m],
            "rest_height_m": round(float(self.rest_height_m), 4),
            "mass_kg": round(float(self.mass_kg), 3),
            "vertices": self.vertex_count,
            "faces": int(sum(len(m.faces) for m in self.meshes)),
            "meshes": [m.name for m in self.meshes],
            "textures": [t.name for t in self.textures],
            "materials": [{"name": m.name, "texture": m.texture, "nir_albedo": m.nir_albedo}
                          for m in self.materials],
            "collision_geoms": sum(1 for g in self.geoms if not g.visual),
        }

    def _prefix(self, instance: int) -> str:
        return f"{self.name}_{int(instance)}."


def _local(name: str, obj: str) -> str:
    return name[len(obj) + 1:]


def object_seed(name: str) -> int:
    """The seed of an object's procedural noise (CRC-32 of its name: stable everywhere)."""
    return zlib.crc32(name.encode("utf-8"))


def get_object(name: str) -> ObjectAsset:
    """Build catalogue object ``name``; the same object on every call."""
    if name not in _BUILDERS:
        raise UnknownNameError("object", name, OBJECT_NAMES)
    design = _BUILDERS[name](np.random.default_rng(object_seed(name)))
    return assemble(name, design)


class Catalogue:
    """Builds each object once and keeps it (the cache lives on this instance: make one per
    run that places many objects)."""

    def __init__(self) -> None:
        self._built: dict[str, ObjectAsset] = {}

    def get(self, name: str) -> ObjectAsset:
        """``get_object(name)``, built on the first call only."""
        if name not in self._built:
            self._built[name] = get_object(name)
        return self._built[name]

    def all(self) -> tuple[ObjectAsset, ...]:
        """All 18 objects in OBJECT_NAMES order."""
        return tuple(self.get(n) for n in OBJECT_NAMES)


def assemble(name: str, design: Design) -> ObjectAsset:
    """Turn a family's ``design`` into an ObjectAsset: recentre on the bounding box, prefix
    names, give the collision pieces the density that makes ``design.mass_kg``."""
    allv = np.concatenate([p.mesh.vertices for p in design.parts])
    lo, hi = allv.min(axis=0), allv.max(axis=0)
    centre = 0.5 * (lo + hi)
    pre = f"{name}."
    meshes, geoms = [], []
    for p in design.parts:
        v = p.mesh.vertices - centre
        v.setflags(write=False)
        f = np.ascontiguousarray(p.mesh.faces, np.int32)
        f.setflags(write=False)
        uv = np.ascontiguousarray(p.mesh.texcoords)
        uv.setflags(write=False)
        meshes.append(MeshAsset(name=pre + p.name, vertices=v, faces=f, texcoords=uv))
        geoms.append(GeomDesc(name=pre + p.name, type="mesh", mesh=pre + p.name,
                              material=pre + p.material, visual=True, collide=False,
                              density=0.0))
    part_mesh = {p.name: p.mesh for p in design.parts}

    def col_volume(g: GeomDesc) -> float:
        if g.type == "mesh":  # a convex part colliding as itself
            return signed_volume(part_mesh[g.mesh].vertices, part_mesh[g.mesh].faces)
        return volume(g)

    total = sum(col_volume(g) for g in design.collision)
    density = design.mass_kg / total
    for g in design.collision:
        # a mesh part's vertices are already recentred; primitives move with the centre
        pos = (0.0, 0.0, 0.0) if g.type == "mesh" else tuple(
            float(x) for x in np.asarray(g.pos) - centre)
        geoms.append(replace(g, name=f"{pre}collide_{g.name}", pos=pos, density=float(density),
                             mesh=None if g.mesh is None else pre + g.mesh,
                             visual=False, collide=True))
    textures = []
    for key, rgb in design.textures.items():
        img = np.ascontiguousarray(rgb, np.uint8)
        img.setflags(write=False)
        textures.append(TextureAsset(name=pre + key, rgb=img))
    materials = tuple(replace(m, name=pre + m.name,
                              texture=None if m.texture is None else pre + m.texture)
                      for m in design.materials)
    return ObjectAsset(name=name, tags=design.tags, size_m=hi - lo,
                       rest_height_m=float(lo[2] - centre[2]), meshes=tuple(meshes),
                       textures=tuple(textures), materials=materials, geoms=tuple(geoms),
                       mass_kg=float(design.mass_kg))
