"""The free floor of a room as an occupancy grid, and shortest paths on it.

The room's fixed bodies (furniture, walls; ``scenes.description.WorldDesc`` bodies that are
not free) are rasterised from above: a cell is occupied when any geom reaching into the
robot's height band covers its centre. Free cells are those at least ``clearance_m`` (the
robot's radius plus a margin) from every occupied cell and from the walls, so a base centre
on a free cell never touches furniture. Paths are 8-connected (diagonal steps only where
both side cells are free, so no corner is cut), lengths in metres: a step costs the cell
size, a diagonal one sqrt(2) times it (Dijkstra). ``experiments.search`` plans the base's
motion and computes SPL's shortest path on it.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass

import numpy as np

from pfmf.errors import InputError

CELL_M = 0.05
"""Grid cell size, metres."""
CLEARANCE_M = 0.32
"""Free cells keep this far from obstacles: the base's radius (0.24 m) plus a margin for
the servo's lag behind its path, metres."""
SAFE_M = 0.26
"""A base centre this far from every obstacle touches none (base radius 0.24 m), metres."""
HEIGHT_BAND_M = (0.03, 1.45)
"""Geoms reaching into this height range (metres above the floor) block the floor: the
rug and the floor itself stay free, ceiling fixtures do not matter."""

_STEPS = ((1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1))


def _quat_mat(q) -> np.ndarray:
    w, x, y, z = (float(v) for v in q)
    n = math.sqrt(w * w + x * x + y * y + z * z) or 1.0
    w, x, y, z = w / n, x / n, y / n, z / n
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def _half_extents(geom) -> np.ndarray | None:
    """(3,) half extents of a geom in its own frame, or None (planes, meshes)."""
    s = list(geom.size) + [0.0] * 3
    if geom.type == "box" or geom.type == "ellipsoid":
        return np.array(s[:3], float)
    if geom.type == "cylinder":
        return np.array([s[0], s[0], s[1]], float)
    if geom.type == "capsule":
        return np.array([s[0], s[0], s[1] + s[0]], float)
    if geom.type == "sphere":
        return np.array([s[0]] * 3, float)
    return None


@dataclass(frozen=True, eq=False)
class FloorGrid:
    """The occupancy grid of a room's floor."""

    origin: tuple[float, float]
    """World (x, y) of cell (0, 0)'s centre, metres."""
    cell_m: float
    """Cell size, metres."""
    occupied: np.ndarray
    """(ny, nx) bool: a fixed body covers the cell (rows: y, columns: x)."""
    free: np.ndarray
    """(ny, nx) bool: a base centre may stand here (clear of obstacles by the clearance)."""
    clear_m: np.ndarray
    """(ny, nx) distance from each cell centre to the nearest obstacle or wall, metres."""

    @property
    def shape(self) -> tuple[int, int]:
        return self.free.shape

    def cell_of(self, xy) -> tuple[int, int]:
        """(row, col) of the cell holding world point ``xy`` (clipped to the grid)."""
        c = int(round((float(xy[0]) - self.origin[0]) / self.cell_m))
        r = int(round((float(xy[1]) - self.origin[1]) / self.cell_m))
        ny, nx = self.shape
        return min(max(r, 0), ny - 1), min(max(c, 0), nx - 1)

    def xy_of(self, cell) -> np.ndarray:
        """World (x, y) of a cell's centre, metres."""
        r, c = cell
        return np.array([self.origin[0] + c * self.cell_m, self.origin[1] + r * self.cell_m])

    def centres(self) -> tuple[np.ndarray, np.ndarray]:
        """(X, Y): (ny, nx) world coordinates of every cell centre."""
        ny, nx = self.shape
        return np.meshgrid(self.origin[0] + np.arange(nx) * self.cell_m,
                           self.origin[1] + np.arange(ny) * self.cell_m)

    def is_free(self, xy) -> bool:
        r, c = self.cell_of(xy)
        return bool(self.free[r, c])

    def is_safe(self, xy, clearance_m: float = SAFE_M) -> bool:
        """Whether a base centre at ``xy`` is at least ``clearance_m`` from every obstacle
        (the base's radius and a little: no contact), a looser test than ``is_free``."""
        r, c = self.cell_of(xy)
        return bool(self.clear_m[r, c] >= clearance_m)

    def segment_free(self, a, b, step_m: float | None = None) -> bool:
        """Whether every point of the segment ``a`` -> ``b`` lies on free cells."""
        a, b = np.asarray(a, float), np.asarray(b, float)
        n = max(2, int(np.ceil(np.linalg.norm(b - a) / (step_m or self.cell_m / 2))) + 1)
        return all(self.is_free(a + (b - a) * t) for t in np.linspace(0.0, 1.0, n))

    def free_cell_at(self, xy) -> tuple[int, int]:
        """The cell of world point ``xy`` when it is free, else the nearest free cell: where
        a path from a base that stopped at the edge of the free floor begins."""
        cell = self.cell_of(xy)
        return cell if self.free[cell] else self.nearest_free(xy)

    def nearest_free(self, xy) -> tuple[int, int]:
        """The free cell nearest to world point ``xy``."""
        X, Y = self.centres()
        d = np.where(self.free, (X - xy[0]) ** 2 + (Y - xy[1]) ** 2, np.inf)
        r, c = np.unravel_index(int(np.argmin(d)), d.shape)
        if not np.isfinite(d[r, c]):
            raise InputError("the room has no free floor")
        return int(r), int(c)

    # --- shortest paths ------------------------------------------------------------------
    def distances(self, start) -> np.ndarray:
        """(ny, nx) path length in metres from cell ``start`` to every cell over free cells
        (inf where unreachable; Dijkstra, 8-connected, no corner cutting)."""
        free = self.free
        ny, nx = free.shape
        dist = np.full((ny, nx), np.inf)
        r0, c0 = start
        if not free[r0, c0]:
            return dist
        dist[r0, c0] = 0.0
        heap = [(0.0, r0, c0)]
        diag = math.sqrt(2.0) * self.cell_m
        while heap:
            d, r, c = heapq.heappop(heap)
            if d > dist[r, c]:
                continue
            for dr, dc in _STEPS:
                rr, cc = r + dr, c + dc
                if not (0 <= rr < ny and 0 <= cc < nx) or not free[rr, cc]:
                    continue
                if dr and dc:
                    if not (free[r, cc] and free[rr, c]):
                        continue
                    nd = d + diag
                else:
                    nd = d + self.cell_m
                if nd < dist[rr, cc] - 1e-12:
                    dist[rr, cc] = nd
                    heapq.heappush(heap, (nd, rr, cc))
        return dist

    def path(self, start, goals: np.ndarray) -> tuple[list[tuple[int, int]], float]:
        """(cells from ``start`` to the nearest of ``goals`` ((ny, nx) bool), its length in
        metres); ([], inf) when no goal is reachable."""
        dist = self.distances(start)
        d = np.where(goals, dist, np.inf)
        r, c = np.unravel_index(int(np.argmin(d)), d.shape)
        if not np.isfinite(d[r, c]):
            return [], math.inf
        # walk back down the distance field
        cells = [(int(r), int(c))]
        diag = math.sqrt(2.0) * self.cell_m
        ny, nx = self.shape
        while (r, c) != tuple(start):
            best = None
            for dr, dc in _STEPS:
                rr, cc = r + dr, c + dc
                if not (0 <= rr < ny and 0 <= cc < nx) or not np.isfinite(dist[rr, cc]):
                    continue
                if dr and dc and not (self.free[r, cc] and self.free[rr, c]):
                    continue
                step = diag if (dr and dc) else self.cell_m
                if abs(dist[rr, cc] + step - dist[r, c]) < 1e-9 and (
                        best is None or dist[rr, cc] < dist[best]):
                    best = (rr, cc)
            r, c = best
            cells.append((int(r), int(c)))
        cells.reverse()
        return cells, float(d.min())


def octile_m(a, b, cell_m: float) -> float:
    """Length of the shortest 8-connected path between cells ``a`` and ``b`` on an empty
    grid, metres."""
    dr, dc = abs(a[0] - b[0]), abs(a[1] - b[1])
    return cell_m * (max(dr, dc) + (math.sqrt(2.0) - 1.0) * min(dr, dc))


def floor_grid(desc, *, cell_m: float = CELL_M, clearance_m: float = CLEARANCE_M,
               height_band_m: tuple[float, float] = HEIGHT_BAND_M,
               obstacles=()) -> FloorGrid:
    """The floor grid of room ``desc`` (a ``WorldDesc`` with ``info["room_size_m"]``):
    fixed bodies' geoms rasterised from above, plus ``obstacles`` ((x, y, radius) discs,
    metres: loose things lying on the floor), free cells ``clearance_m`` clear."""
    size = desc.info.get("room_size_m")
    if size is None:
        raise InputError(f"world {desc.name!r} has no info['room_size_m']: not a room")
    sx, sy = float(size[0]) / 2, float(size[1]) / 2
    nx, ny = int(round(2 * sx / cell_m)), int(round(2 * sy / cell_m))
    origin = (-sx + cell_m / 2, -sy + cell_m / 2)
    X, Y = np.meshgrid(origin[0] + np.arange(nx) * cell_m, origin[1] + np.arange(ny) * cell_m)
    occ = np.zeros((ny, nx), bool)
    lo, hi = height_band_m
    for body in desc.bodies:
        if body.free:
            continue
        Rb, pb = _quat_mat(body.quat), np.asarray(body.pos, float)
        for g in body.geoms:
            h = _half_extents(g)
            if h is None:
                continue
            R = Rb @ _quat_mat(g.quat)
            c = Rb @ np.asarray(g.pos, float) + pb
            ext = np.abs(R) @ h  # world half extents of the rotated geom
            if c[2] + ext[2] < lo or c[2] - ext[2] > hi:
                continue
            upright = abs(R[2, 2]) > 0.999
            dx, dy = X - c[0], Y - c[1]
            if upright and g.type in ("cylinder", "capsule", "sphere"):
                inside = dx * dx + dy * dy <= h[0] * h[0]
            elif upright:
                lx = R[0, 0] * dx + R[1, 0] * dy
                ly = R[0, 1] * dx + R[1, 1] * dy
                inside = (np.abs(lx) <= h[0]) & (np.abs(ly) <= h[1])
            else:
                inside = (np.abs(dx) <= ext[0]) & (np.abs(dy) <= ext[1])
            occ |= inside
    for x, y, radius in obstacles:
        occ |= (X - x) ** 2 + (Y - y) ** 2 <= radius * radius
    # distance of every cell centre to the nearest occupied centre or wall
    clear = np.minimum(np.minimum(X + sx, sx - X), np.minimum(Y + sy, sy - Y))
    if occ.any():
        import cv2

        pad = (~occ).astype(np.uint8)
        d = cv2.distanceTransform(pad, cv2.DIST_L2, cv2.DIST_MASK_PRECISE) * cell_m
        clear = np.minimum(clear, d - cell_m / 2)
    return FloorGrid(origin=origin, cell_m=cell_m, occupied=occ, free=clear >= clearance_m,
                     clear_m=clear)
