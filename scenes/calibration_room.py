"""The calibration room: a closed 5 x 5 x 2.6 m room with a few primitives, a textured
checkerboard mesh and two lamps: the known geometry the rig's tests measure against.

World axes: z up, floor at z = 0, the room spans x, y in [-2.5, 2.5].
"""

from __future__ import annotations

import numpy as np
from pfmf.scenes.description import (
    BodyDesc,
    GeomDesc,
    LampDesc,
    MaterialDesc,
    MeshAsset,
    TextureAsset,
    WorldDesc,
)

ROOM_HALF_M = 2.5
ROOM_HEIGHT_M = 2.6
BOARD_SQUARES = (8, 6)
BOARD_SQUARE_M = 0.08


def look_at(eye, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """(4, 4) pose in OpenCV axes (x right, y down, z forward) of a camera at ``eye``
    looking at ``target`` with world ``up`` pointing up in the image."""
    eye = np.asarray(eye, dtype=np.float64)
    z = np.asarray(target, dtype=np.float64) - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, np.asarray(up, dtype=np.float64))
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, y, z, eye
    return T


def checker_texture(squares: tuple[int, int] = BOARD_SQUARES, px: int = 32) -> np.ndarray:
    """(H, W, 3) uint8 RGB checkerboard with a red marker in the top-left square."""
    nx, ny = squares
    yy, xx = np.mgrid[0:ny * px, 0:nx * px]
    board = ((xx // px + yy // px) % 2).astype(np.uint8) * 215 + 20
    rgb = np.repeat(board[:, :, None], 3, axis=2)
    rgb[px // 4:px * 3 // 4, px // 4:px * 3 // 4] = (220, 30, 30)
    return rgb


def board_mesh(name: str, size_m: tuple[float, float]) -> MeshAsset:
    """A thin plate in its x-z plane (facing -y), texture row 0 at the top (+z), u along +x."""
    w, h = size_m
    t = 0.01
    xs, zs, ys = (-w / 2, w / 2), (-h / 2, h / 2), (-t / 2, t / 2)
    v = np.array([[x, y, z] for y in ys for z in zs for x in xs])  # 8 corners
    # vertex index = 4*iy + 2*iz + ix
    uv = np.array([[ix, iz] for _iy in (0, 1) for iz in (0, 1) for ix in (0, 1)], float)
    faces = np.array([
        [0, 1, 3], [0, 3, 2],        # front (y = -t/2), normal -y
        [4, 6, 7], [4, 7, 5],        # back, normal +y
        [0, 2, 6], [0, 6, 4],        # x = -w/2
        [1, 5, 7], [1, 7, 3],        # x = +w/2
        [0, 4, 5], [0, 5, 1],        # bottom
        [2, 3, 7], [2, 7, 6],        # top
    ], dtype=np.int32)
    return MeshAsset(name=name, vertices=v, faces=faces, texcoords=uv)


def _wall(name: str, pos, size, material: str) -> GeomDesc:
    return GeomDesc(name=name, type="box", size=size, pos=pos, material=material)


def calibration_room() -> WorldDesc:
    """The calibration room (instances 1-4: red box, green sphere, blue cylinder, board)."""
    H, R = ROOM_HEIGHT_M, ROOM_HALF_M
    tex = TextureAsset("calib_checker", checker_texture())
    materials = (
        MaterialDesc("calib_floor", rgba=(0.55, 0.5, 0.45, 1), nir_albedo=0.5, specular=0.1),
        MaterialDesc("calib_wall", rgba=(0.8, 0.8, 0.78, 1), nir_albedo=0.75, specular=0.05),
        MaterialDesc("calib_table", rgba=(0.45, 0.3, 0.18, 1), nir_albedo=0.4),
        MaterialDesc("calib_red", rgba=(0.8, 0.12, 0.1, 1), nir_albedo=0.7),
        MaterialDesc("calib_green", rgba=(0.15, 0.7, 0.2, 1), nir_albedo=0.5),
        MaterialDesc("calib_blue", rgba=(0.1, 0.2, 0.8, 1), nir_albedo=0.25),
        MaterialDesc("calib_board", texture="calib_checker", nir_albedo=0.6, specular=0.05),
    )
    room = BodyDesc(name="calib_room", geoms=(
        GeomDesc("calib_floor", "plane", size=(R, R, 0.1), material="calib_floor"),
        _wall("calib_wall_n", (0, R + 0.05, H / 2), (R, 0.05, H / 2), "calib_wall"),
        _wall("calib_wall_s", (0, -R - 0.05, H / 2), (R, 0.05, H / 2), "calib_wall"),
        _wall("calib_wall_e", (R + 0.05, 0, H / 2), (0.05, R, H / 2), "calib_wall"),
        _wall("calib_wall_w", (-R - 0.05, 0, H / 2), (0.05, R, H / 2), "calib_wall"),
        _wall("calib_ceiling", (0, 0, H + 0.05), (R, R, 0.05), "calib_wall"),
        GeomDesc("calib_table_top", "box", size=(0.6, 0.4, 0.02), pos=(0, 0.6, 0.7),
                 material="calib_table"),
        *(GeomDesc(f"calib_table_leg{i}", "box", size=(0.02, 0.02, 0.34),
                   pos=(sx * 0.55, 0.6 + sy * 0.35, 0.34), material="calib_table")
          for i, (sx, sy) in enumerate(((-1, -1), (-1, 1), (1, -1), (1, 1)))),
    ))
    top = 0.72
    bodies = (
        room,
        BodyDesc("calib_red_box", (GeomDesc("calib_red_box_g", "box", size=(0.08, 0.06, 0.1),
                                            material="calib_red"),),
                 pos=(-0.35, 0.55, top + 0.1), free=True, instance=1, object_name="red_box"),
        BodyDesc("calib_green_sphere", (GeomDesc("calib_green_sphere_g", "sphere",
                                                 size=(0.09,), material="calib_green"),),
                 pos=(0.0, 0.7, top + 0.09), free=True, instance=2, object_name="green_sphere"),
        BodyDesc("calib_blue_cylinder", (GeomDesc("calib_blue_cylinder_g", "cylinder",
                                                  size=(0.06, 0.12), material="calib_blue"),),
                 pos=(0.35, 0.5, top + 0.12), free=True, instance=3,
                 object_name="blue_cylinder"),
        BodyDesc("calib_board", (GeomDesc("calib_board_g", "mesh", mesh="calib_board_mesh",
                                          material="calib_board"),),
                 pos=(0.0, 2.2, 1.3), instance=4, object_name="checkerboard"),
    )
    lamps = (
        LampDesc("calib_lamp_ceiling", pos=(0.0, 0.0, H - 0.05), dir=(0, 0, -1),
                 cutoff_deg=85.0, diffuse=(0.55, 0.55, 0.52)),
        LampDesc("calib_lamp_side", pos=(-2.0, -1.5, 2.2), dir=(0.55, 0.6, -0.5),
                 cutoff_deg=60.0, diffuse=(0.35, 0.35, 0.33)),
    )
    size = (BOARD_SQUARES[0] * BOARD_SQUARE_M, BOARD_SQUARES[1] * BOARD_SQUARE_M)
    return WorldDesc(
        name="calibration_room", bodies=bodies, lamps=lamps,
        meshes=(board_mesh("calib_board_mesh", size),), textures=(tex,),
        materials=materials, extent=6.0,
        info={"supports": [{"name": "calib_table", "center": (0.0, 0.6, top),
                            "half_size": (0.6, 0.4)}]},
    )


def calibration_viewpoints() -> list[tuple[str, np.ndarray]]:
    """A few (name, T_world_rig) views of the calibration room, 1.5-4 m from what they see."""
    target = (0.0, 0.6, 0.85)
    return [
        ("front", look_at((0.0, -1.0, 1.25), target)),
        ("left", look_at((-1.6, -0.8, 1.4), target)),
        ("right", look_at((1.7, -0.6, 1.1), target)),
        ("board", look_at((0.2, -1.5, 1.35), (0.0, 2.2, 1.3))),
        ("close", look_at((0.0, -0.2, 1.05), target)),
    ]
