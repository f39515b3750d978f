"""Compile a ``scenes.description.WorldDesc`` into a MuJoCo world with ``mujoco.MjSpec``.

The world holds the room, the target objects (free bodies), every lamp, and the rig's
three cameras ``ccd_left``, ``ccd_right``, ``tof`` (placed from ``T_world_rig``, OpenCV rig
axes converted to MuJoCo camera axes once, in ``cv_to_mj_quat``; or on the head of a
``sim.robot`` robot). Cameras and free bodies move at run time without
recompiling.

Files: ``World.to_xml()`` is MJCF with every mesh inline and every texture referred to as
``textures/<name>.png``; ``World.texture_files()`` gives those PNGs (``from_xml_string(xml,
assets)`` accepts them as its assets) and ``World.write_xml(dir)`` writes ``scene.xml``
with a ``textures/`` folder beside it, so ``mujoco.MjModel.from_xml_path`` loads it.

Texture coordinates follow the OBJ/OpenGL convention: ``v = 0`` is the bottom row of the
texture image, ``v = 1`` its top row (row 0 of ``TextureAsset.rgb``), ``u`` left to right.
"""

from __future__ import annotations

import copy
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import cv2
import mujoco
import numpy as np
from pfmf.scenes.description import BodyDesc, GeomDesc, LampDesc, WorldDesc
from pfmf.scenes.lighting import preset as lighting_preset
from pfmf.sim import lighting as _lighting
from pfmf.sim.physics import settling_physics
from pfmf.sim.rig import CAMERA_NAMES, RigConfig, T_rig_cam, camera_K, camera_size

from pfmf.errors import InputError, UnknownNameError
from pfmf.fileio import atomic_write_bytes, atomic_write_text

_GEOM_TYPES = {
    "plane": mujoco.mjtGeom.mjGEOM_PLANE,
    "box": mujoco.mjtGeom.mjGEOM_BOX,
    "sphere": mujoco.mjtGeom.mjGEOM_SPHERE,
    "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
    "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
    "ellipsoid": mujoco.mjtGeom.mjGEOM_ELLIPSOID,
    "mesh": mujoco.mjtGeom.mjGEOM_MESH,
}

#: OpenCV camera axes (x right, y down, z forward) -> MuJoCo camera axes (x right, y up,
#: looking along -z): R_world_mjcam = R_world_cvcam @ CV_TO_MJ.
CV_TO_MJ = np.diag([1.0, -1.0, -1.0])

#: pixel pitch used to express intrinsics as MuJoCo's sensor size, metres per pixel
_PIXEL_PITCH_M = 1e-5


@dataclass(frozen=True)
class QualityPreset:
    """Render quality of a compiled world."""

    name: str
    """Preset name."""
    shadow_lamps: int
    """How many lamps cast shadows (the brightest ``castshadow`` lamps; 0: none). Each
    shadow map is one more render pass per image (its cost: ``docs/results/benchmarks.md``)."""
    shadowsize: int
    """Shadow map size, texels per side."""
    offsamples: int
    """Multisampling samples of the offscreen buffer (0: none)."""


def quality_preset(name: str) -> QualityPreset:
    """The ``fast`` (no shadows, no multisampling) or ``quality`` (shadows of the two
    brightest lamps, 1024^2 maps, 4x MSAA) preset."""
    presets = {
        "fast": QualityPreset("fast", shadow_lamps=0, shadowsize=0, offsamples=0),
        "quality": QualityPreset("quality", shadow_lamps=2, shadowsize=1024, offsamples=4),
    }
    if name not in presets:
        raise UnknownNameError("quality preset", name, presets)
    return presets[name]


def cv_to_mj_quat(R_world_cvcam: np.ndarray) -> np.ndarray:
    """(4,) MuJoCo (w, x, y, z) quaternion of a camera whose OpenCV-axes rotation is given."""
    R = np.asarray(R_world_cvcam, dtype=np.float64) @ CV_TO_MJ
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, R.reshape(-1))
    return q


def _check_pose(T: np.ndarray, what: str) -> np.ndarray:
    T = np.asarray(T, dtype=np.float64)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise InputError(f"{what} must be a finite (4, 4) matrix, got shape {T.shape}")
    R = T[:3, :3]
    if not np.allclose(R @ R.T, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
        raise InputError(f"{what} rotation is not a proper rotation matrix")
    return T


class World:
    """A compiled MuJoCo world: model, data, instance map, lamps, rig cameras."""

    def __init__(self, spec: mujoco.MjSpec, model: mujoco.MjModel, desc: WorldDesc,
                 rig: RigConfig, quality: QualityPreset):
        self.spec = spec
        self.model = model
        self.data = mujoco.MjData(model)
        self.desc = desc
        self.rig = rig
        self.quality = quality
        body_inst = {b.name: b.instance for b in desc.bodies}
        names = [model.body(int(i)).name for i in model.geom_bodyid]
        #: (ngeom,) int32 geom id -> instance id (0 = room / background)
        self.geom_instance = np.array([body_inst.get(n, 0) for n in names], dtype=np.int32)
        #: instance id -> object name (target objects only)
        self.instances = {b.instance: (b.object_name or b.name)
                          for b in desc.bodies if b.instance > 0}
        #: lamp name -> MuJoCo light id
        self.lamp_ids = {lamp.name: model.light(lamp.name).id for lamp in desc.lamps}
        #: rig camera name -> MuJoCo camera id
        self.camera_ids = {n: model.camera(n).id for n in CAMERA_NAMES}
        self.free_bodies = tuple(b.name for b in desc.bodies if b.free)
        nir = {m.name: m.nir_albedo for m in desc.materials}
        default_nir = 0.6
        geom_nir = []
        for g in range(model.ngeom):
            mat = int(model.geom_matid[g])
            geom_nir.append(nir.get(model.material(mat).name, default_nir) if mat >= 0
                            else default_nir)
        #: (ngeom,) float32 near-infrared albedo of each geom's material, for the TOF
        self.geom_nir_albedo = np.array(geom_nir, dtype=np.float32)
        self._T_world_rig = np.eye(4)
        mujoco.mj_forward(model, self.data)

    # --- rig -----------------------------------------------------------------------------
    @property
    def T_world_rig(self) -> np.ndarray:
        """(4, 4) pose of the rig frame (the TOF's optical centre) in the world, OpenCV axes."""
        return self._T_world_rig

    def T_world_cam(self, name: str) -> np.ndarray:
        """(4, 4) pose of rig camera ``name`` in the world, OpenCV axes."""
        return self.T_world_rig @ T_rig_cam(self.rig, name)

    def set_rig_pose(self, T_world_rig: np.ndarray) -> None:
        """Move the three rig cameras (no recompile). ``T_world_rig``: (4, 4), OpenCV axes."""
        T_world_rig = _check_pose(T_world_rig, "T_world_rig")
        self._T_world_rig = T_world_rig.copy()
        for name, cam_id in self.camera_ids.items():
            T = self.T_world_cam(name)
            # rig cameras are children of the world body: model pose == world pose
            self.model.cam_pos[cam_id] = T[:3, 3]
            self.model.cam_quat[cam_id] = cv_to_mj_quat(T[:3, :3])
            self.data.cam_xpos[cam_id] = T[:3, 3]
            self.data.cam_xmat[cam_id] = (T[:3, :3] @ CV_TO_MJ).reshape(-1)

    # --- free bodies ---------------------------------------------------------------------
    def _free_qpos_adr(self, body_name: str) -> int:
        if body_name not in self.free_bodies:
            raise UnknownNameError("free body", body_name, self.free_bodies)
        body = self.model.body(body_name)
        return int(self.model.jnt_qposadr[int(body.jntadr[0])])

    def set_body_pose(self, body_name: str, pos, quat) -> None:
        """Place free body ``body_name`` at ``pos`` (3,) metres, ``quat`` (4,) (w, x, y, z)."""
        adr = self._free_qpos_adr(body_name)
        q = np.asarray(quat, dtype=np.float64)
        n = np.linalg.norm(q)
        if q.shape != (4,) or not np.isfinite(n) or n == 0:
            raise InputError(f"quat of {body_name!r} must be a non-zero (4,) quaternion")
        p = np.asarray(pos, dtype=np.float64)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise InputError(f"pos of {body_name!r} must be a finite (3,) vector")
        self.data.qpos[adr:adr + 3] = p
        self.data.qpos[adr + 3:adr + 7] = q / n
        dof = int(self.model.jnt_dofadr[int(self.model.body(body_name).jntadr[0])])
        self.data.qvel[dof:dof + 6] = 0.0
        self.forward()

    def body_poses(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Free body name -> (pos (3,), quat (4,) w-x-y-z), from the current state."""
        out = {}
        for name in self.free_bodies:
            adr = self._free_qpos_adr(name)
            out[name] = (self.data.qpos[adr:adr + 3].copy(), self.data.qpos[adr + 3:adr + 7].copy())
        return out

    def forward(self) -> None:
        """Recompute positions (after changing qpos) and keep the rig cameras in place."""
        mujoco.mj_forward(self.model, self.data)

    # --- files ---------------------------------------------------------------------------
    def texture_files(self) -> dict[str, bytes]:
        """``textures/<name>.png`` -> PNG bytes of every texture (the assets of to_xml)."""
        out = {}
        for tex in self.desc.textures:
            ok, buf = cv2.imencode(".png", np.ascontiguousarray(tex.rgb[:, :, ::-1]))
            if not ok:
                raise InputError(f"texture {tex.name!r} cannot be encoded as PNG")
            out[f"textures/{tex.name}.png"] = buf.tobytes()
        return out

    def _synced_spec(self) -> mujoco.MjSpec:
        s = self.spec.copy()
        m = self.model
        for cam_id in self.camera_ids.values():
            c = s.camera(m.camera(cam_id).name)
            c.pos = m.cam_pos[cam_id].copy()
            c.quat = m.cam_quat[cam_id].copy()
        for name, lid in self.lamp_ids.items():
            light = s.light(name)
            light.diffuse = m.light_diffuse[lid].copy()
            light.ambient = m.light_ambient[lid].copy()
            light.specular = m.light_specular[lid].copy()
            light.active = bool(m.light_active[lid])
        hl = s.visual.headlight
        hl.ambient = m.vis.headlight.ambient.copy()
        hl.diffuse = m.vis.headlight.diffuse.copy()
        hl.specular = m.vis.headlight.specular.copy()
        hl.active = int(m.vis.headlight.active)
        for name, (pos, quat) in self.body_poses().items():
            b = s.body(name)
            b.pos = pos
            b.quat = quat
        physics = copy.copy(m)
        settling_physics(physics, self.free_bodies)
        write_physics(s, physics)
        return s

    def to_xml(self) -> str:
        """MJCF of the world in its current state (cameras, lighting, free-body poses) with
        its physics: the model's options and per-geom contact values, the free bodies
        carrying the settling contact model (``sim.physics.settling_physics``), so stock
        MuJoCo stepping the file keeps a settled scene at rest. Textures are referred to as
        ``textures/<name>.png`` (see ``texture_files``)."""
        s = self._synced_spec()
        files = self.texture_files()
        with tempfile.TemporaryDirectory(prefix="pfmf_xml_") as tmp:
            for rel, data in files.items():
                p = Path(tmp) / rel
                p.parent.mkdir(parents=True, exist_ok=True)
                p.write_bytes(data)
            for tex in s.textures:
                if tex.name in {t.name for t in self.desc.textures}:
                    tex.file = f"textures/{tex.name}.png"
                    tex.data = b""
            s.modelfiledir = tmp + os.sep
            return s.to_xml()

    def write_xml(self, directory: str | os.PathLike, filename: str = "scene.xml") -> Path:
        """Write ``directory/filename`` and its ``textures/`` (atomic writes); returns the path."""
        directory = Path(directory)
        xml = self.to_xml()
        for rel, data in self.texture_files().items():
            atomic_write_bytes(directory / rel, data)
        return atomic_write_text(directory / filename, xml)


#: per-geom contact fields written from a compiled model into a spec (``write_physics``)
#: (those this MuJoCo version has on both)
_GEOM_PHYSICS = ("condim", "friction", "solref", "solimp", "solmix", "margin", "gap", "priority",
                 "adhesion")


def write_physics(spec: mujoco.MjSpec, model: mujoco.MjModel) -> None:
    """Write ``model``'s physics into ``spec`` in place: every ``mjOption`` field (timestep,
    integrator, cone, impratio, solver, no-slip, gravity, ...) and each named geom's contact
    values (condim, friction, solref, solimp, margin, gap, priority, adhesion, and solmix
    where MuJoCo has it per geom), so that a model compiled from ``spec`` steps like
    ``model``."""
    for key in dir(spec.option):
        if not key.startswith("_") and hasattr(model.opt, key):
            value = getattr(model.opt, key)
            setattr(spec.option, key, value.copy() if isinstance(value, np.ndarray) else value)
    keys = [k for k in _GEOM_PHYSICS if hasattr(model, f"geom_{k}")]
    for g in range(model.ngeom):
        name = model.geom(g).name
        if not name:
            continue
        sg = spec.geom(name)
        for key in keys:
            value = getattr(model, f"geom_{key}")[g]
            setattr(sg, key, value.copy() if isinstance(value, np.ndarray) else value.item())


def _add_geom(body, g: GeomDesc, desc_meshes: set[str], materials: set[str]) -> None:
    if g.type not in _GEOM_TYPES:
        raise UnknownNameError("geom type", g.type, _GEOM_TYPES)
    kw = dict(name=g.name, type=_GEOM_TYPES[g.type], pos=list(g.pos), quat=list(g.quat),
              group=0 if g.visual else 3, density=g.density,
              friction=[g.friction, 0.005, 0.0001],
              contype=1 if g.collide else 0, conaffinity=1 if g.collide else 0)
    if g.type == "mesh":
        if g.mesh not in desc_meshes:
            raise UnknownNameError(f"mesh (geom {g.name!r})", g.mesh, desc_meshes)
        kw["meshname"] = g.mesh
    else:
        size = list(g.size) + [0.0] * (3 - len(g.size))
        kw["size"] = size[:3]
    if g.material is not None:
        if g.material not in materials:
            raise UnknownNameError(f"material (geom {g.name!r})", g.material, materials)
        kw["material"] = g.material  # a geom rgba would override the material's colour
    else:
        kw["rgba"] = list(g.rgba)
    body.add_geom(**kw)


def _add_body(spec: mujoco.MjSpec, b: BodyDesc, meshes: set[str], materials: set[str]) -> None:
    body = spec.worldbody.add_body(name=b.name, pos=list(b.pos), quat=list(b.quat))
    if b.free:
        body.add_freejoint(name=f"{b.name}_free")
    for g in b.geoms:
        _add_geom(body, g, meshes, materials)


def _add_lamp(spec: mujoco.MjSpec, lamp: LampDesc, shadow: bool) -> None:
    spec.worldbody.add_light(
        name=lamp.name, pos=list(lamp.pos), dir=list(lamp.dir),
        type=(mujoco.mjtLightType.mjLIGHT_DIRECTIONAL if lamp.directional
              else mujoco.mjtLightType.mjLIGHT_SPOT),
        castshadow=bool(shadow),
        cutoff=float(lamp.cutoff_deg), exponent=1.0,
        attenuation=list(lamp.attenuation), diffuse=list(lamp.diffuse),
        ambient=[0.0, 0.0, 0.0], specular=[0.1, 0.1, 0.1])


def _add_camera(parent, rig: RigConfig, name: str, pos=None, quat=None) -> None:
    """Rig camera ``name`` on body ``parent`` (``spec.worldbody`` or a link), at ``pos`` /
    ``quat`` (MuJoCo camera axes) in that body's frame when given."""
    K = camera_K(rig, name)
    w, h = camera_size(rig, name)
    cam = parent.add_camera(name=name)
    if pos is not None:
        cam.pos = list(pos)
        cam.quat = list(quat)
    cam.resolution = [w, h]
    cam.sensor_size = [w * _PIXEL_PITCH_M, h * _PIXEL_PITCH_M]
    cam.focal_pixel = [float(K[0, 0]), float(K[1, 1])]
    # MuJoCo's principal point offset is from the image centre, (W - 1) / 2 in OpenCV pixels
    cam.principal_pixel = [float(K[0, 2] - (w - 1) / 2.0), float(K[1, 2] - (h - 1) / 2.0)]


def build_world(desc: WorldDesc, *, rig: RigConfig, T_world_rig: np.ndarray,
                quality: str = "fast") -> World:
    """Compile ``desc`` with the rig's cameras at ``T_world_rig`` (4, 4, OpenCV rig axes).

    Lamps start at their ``diffuse`` colours with the ``normal`` headlight
    (``scenes.lighting.preset``); change lighting at run time with ``sim.lighting.apply``.
    A robot carrying the rig is built by ``sim.robot.build_robot_world``.
    """
    preset = quality_preset(quality)
    T_world_rig = _check_pose(T_world_rig, "T_world_rig")
    spec = world_spec(desc, rig=rig, preset=preset)
    for name in CAMERA_NAMES:
        _add_camera(spec.worldbody, rig, name)
    world = World(spec, compile_spec(spec, desc), desc, rig, preset)
    _lighting.apply(world.model, lighting_preset("normal", desc.lamps))
    world.set_rig_pose(T_world_rig)
    return world


def world_spec(desc: WorldDesc, *, rig: RigConfig, preset: QualityPreset) -> mujoco.MjSpec:
    """The MjSpec of ``desc`` (textures, materials, meshes, bodies, lamps) with the render
    settings of ``preset`` and an offscreen buffer for ``rig``; the rig's cameras are not
    in it yet (``build_world`` puts them in the world, ``sim.robot`` on a robot's head)."""
    spec = mujoco.MjSpec()
    spec.modelname = desc.name
    spec.compiler.degree = True
    spec.stat.extent = float(desc.extent)
    spec.stat.center = [0.0, 0.0, 0.0]
    vis = spec.visual
    # clipping planes are fractions of the extent: 2 cm near, 3x the room far
    vis.map.znear = 0.02 / float(desc.extent)
    vis.map.zfar = 3.0
    w_max = max(rig.ccd.width, rig.tof.width)
    h_max = max(rig.ccd.height, rig.tof.height)
    vis.global_.offwidth = int(w_max)
    vis.global_.offheight = int(h_max)
    vis.quality.shadowsize = int(preset.shadowsize)
    vis.quality.offsamples = int(preset.offsamples)
    for t in desc.textures:
        rgb = np.ascontiguousarray(t.rgb, dtype=np.uint8)
        if rgb.ndim != 3 or rgb.shape[2] != 3:
            raise InputError(f"texture {t.name!r} must be (H, W, 3) uint8, got {rgb.shape}")
        tex = spec.add_texture(name=t.name, type=mujoco.mjtTexture.mjTEXTURE_2D,
                               width=rgb.shape[1], height=rgb.shape[0], nchannel=3)
        tex.data = rgb.tobytes()
    tex_names = {t.name for t in desc.textures}
    if any(c > 0 for c in desc.background_rgb):
        spec.add_texture(name="pfmf_sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
                         builtin=mujoco.mjtBuiltin.mjBUILTIN_FLAT,
                         rgb1=list(desc.background_rgb), rgb2=list(desc.background_rgb),
                         width=8, height=8)
    for m in desc.materials:
        mat = spec.add_material(name=m.name, rgba=list(m.rgba), texrepeat=list(m.texrepeat),
                                texuniform=bool(m.texuniform), specular=m.specular,
                                shininess=m.shininess, reflectance=m.reflectance)
        if m.texture is not None:
            if m.texture not in tex_names:
                raise UnknownNameError(f"texture (material {m.name!r})", m.texture, tex_names)
            mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = m.texture
    for mesh in desc.meshes:
        v = np.asarray(mesh.vertices, dtype=np.float64)
        f = np.asarray(mesh.faces, dtype=np.int32)
        kw = dict(name=mesh.name, uservert=v.ravel().tolist(), userface=f.ravel().tolist())
        if mesh.texcoords is not None:
            uv = np.asarray(mesh.texcoords, dtype=np.float64).copy()
            uv[:, 1] = 1.0 - uv[:, 1]  # OBJ convention in, MuJoCo's (v from the top row) out
            kw["usertexcoord"] = uv.ravel().tolist()
        spec.add_mesh(**kw)
    mesh_names = {m.name for m in desc.meshes}
    mat_names = {m.name for m in desc.materials}
    for b in desc.bodies:
        _add_body(spec, b, mesh_names, mat_names)
    casters = sorted((lp for lp in desc.lamps if lp.castshadow),
                     key=lambda lp: -float(np.dot(lp.diffuse, (0.299, 0.587, 0.114))))
    shadowed = {lp.name for lp in casters[:preset.shadow_lamps]}
    for lamp in desc.lamps:
        _add_lamp(spec, lamp, lamp.name in shadowed)
    return spec


def compile_spec(spec: mujoco.MjSpec, desc: WorldDesc) -> mujoco.MjModel:
    """Compile ``spec``; a failure names the world ``desc``."""
    try:
        return spec.compile()
    except ValueError as exc:
        raise InputError(f"world {desc.name!r} does not compile: {exc}") from None
