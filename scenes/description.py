"""Plain-data description of a MuJoCo world: what is in the room, never how it is rendered.

``scenes/`` builds these values (the 18 catalogue objects, the living room, the calibration
room); ``sim/world.py`` compiles them into a MuJoCo model with ``mujoco.MjSpec``.
Quaternions are (w, x, y, z) as in MuJoCo; lengths in metres; colours in [0, 1] RGB(A).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True, eq=False)
class MeshAsset:
    """A triangle mesh with per-vertex texture coordinates."""

    name: str
    """Unique asset name."""
    vertices: np.ndarray
    """(V, 3) float64 vertex positions in the body frame, metres."""
    faces: np.ndarray
    """(F, 3) int32 vertex indices, counter-clockwise seen from outside (outward normals)."""
    texcoords: np.ndarray | None = None
    """(V, 2) float64 UV coordinates in [0, 1], or None for an untextured mesh."""


@dataclass(frozen=True, eq=False)
class TextureAsset:
    """A 2D texture image made by code."""

    name: str
    """Unique asset name."""
    rgb: np.ndarray
    """(H, W, 3) uint8 RGB image (row 0 at the top, as an image file)."""


@dataclass(frozen=True)
class MaterialDesc:
    """A surface material."""

    name: str
    """Unique asset name."""
    rgba: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    """Base colour, multiplied with the texture if any."""
    texture: str | None = None
    """Name of a TextureAsset, or None."""
    texrepeat: tuple[float, float] = (1.0, 1.0)
    """Texture repeats (for tiled room surfaces)."""
    texuniform: bool = False
    """MuJoCo texuniform (repeat per metre rather than per object)."""
    specular: float = 0.3
    """Specular intensity in [0, 1]."""
    shininess: float = 0.3
    """Shininess in [0, 1]."""
    reflectance: float = 0.0
    """Mirror reflectance in [0, 1] (0: none)."""
    nir_albedo: float = 0.6
    """Diffuse reflectivity at the TOF's near-infrared wavelength, in [0, 1]. Sets the TOF
    return amplitude (hence noise and invalid pixels); independent of visible lighting."""


@dataclass(frozen=True)
class GeomDesc:
    """One geom of a body."""

    name: str
    """Unique geom name."""
    type: str
    """``plane``, ``box``, ``sphere``, ``capsule``, ``cylinder``, ``ellipsoid`` or ``mesh``."""
    size: tuple[float, ...] = (0.0, 0.0, 0.0)
    """MuJoCo size parameters (half-sizes, radii); ignored for meshes."""
    pos: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Position in the body frame, metres."""
    quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    """Orientation in the body frame (w, x, y, z)."""
    material: str | None = None
    """Name of a MaterialDesc, or None (then ``rgba`` is used)."""
    rgba: tuple[float, float, float, float] = (0.7, 0.7, 0.7, 1.0)
    """Colour when no material is given."""
    mesh: str | None = None
    """Name of a MeshAsset for type ``mesh``."""
    visual: bool = True
    """Rendered (group 0) when True; collision-only parts are hidden (group 3)."""
    collide: bool = True
    """Takes part in contacts."""
    density: float = 500.0
    """kg/m^3, for the inertia of free bodies."""
    friction: float = 0.9
    """Sliding friction coefficient."""


@dataclass(frozen=True)
class BodyDesc:
    """A rigid body: a piece of furniture (fixed) or a target object (free)."""

    name: str
    """Unique body name."""
    geoms: tuple[GeomDesc, ...]
    """Its geoms."""
    pos: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Position in the world, metres."""
    quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    """Orientation in the world (w, x, y, z)."""
    free: bool = False
    """Has a free joint (target objects that physics settles)."""
    instance: int = 0
    """Ground-truth instance id (> 0 for target objects; 0 for the room)."""
    object_name: str | None = None
    """Catalogue name of a target object, None for room furniture."""


@dataclass(frozen=True)
class LampDesc:
    """A light source; its colour and intensity are set at run time (a
    ``scenes.lighting.Lighting``, applied by ``sim.lighting.apply``)."""

    name: str
    """Unique light name (``Lighting`` refers to lamps by this name)."""
    pos: tuple[float, float, float]
    """Position in the world, metres."""
    dir: tuple[float, float, float] = (0.0, 0.0, -1.0)
    """Direction the lamp points."""
    directional: bool = False
    """Directional (sun-like) rather than a spot/point light."""
    castshadow: bool = True
    """Casts shadows (only rendered with the ``quality`` preset)."""
    cutoff_deg: float = 80.0
    """Spot cutoff angle, degrees."""
    attenuation: tuple[float, float, float] = (1.0, 0.0, 0.0)
    """Constant, linear, quadratic attenuation."""
    diffuse: tuple[float, float, float] = (0.6, 0.6, 0.6)
    """Diffuse RGB under ``normal`` lighting."""


@dataclass(frozen=True, eq=False)
class WorldDesc:
    """A whole world: room furniture, target objects, lamps and assets."""

    name: str
    """World name (becomes the MJCF model name)."""
    bodies: tuple[BodyDesc, ...]
    """Fixed furniture and free target objects."""
    lamps: tuple[LampDesc, ...]
    """All lamps (lights cannot be added after compiling)."""
    meshes: tuple[MeshAsset, ...] = ()
    """Mesh assets referred to by geoms."""
    textures: tuple[TextureAsset, ...] = ()
    """Texture assets referred to by materials."""
    materials: tuple[MaterialDesc, ...] = ()
    """Materials referred to by geoms."""
    extent: float = 6.0
    """Size of the world, metres (sets MuJoCo's clipping planes)."""
    background_rgb: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Colour seen where nothing is hit (normally never: rooms are closed)."""
    info: dict = field(default_factory=dict)
    """Free-form extra data (support surfaces, for instance)."""

    def merged(self, *others: WorldDesc, name: str | None = None) -> WorldDesc:
        """This world with the bodies, lamps and assets of ``others`` added."""
        parts = (self, *others)
        return WorldDesc(
            name=name or self.name,
            bodies=tuple(b for w in parts for b in w.bodies),
            lamps=tuple(lamp for w in parts for lamp in w.lamps),
            meshes=tuple(m for w in parts for m in w.meshes),
            textures=tuple(t for w in parts for t in w.textures),
            materials=tuple(m for w in parts for m in w.materials),
            extent=max(w.extent for w in parts),
            background_rgb=self.background_rgb,
            info={k: v for w in parts for k, v in w.info.items()},
        )
