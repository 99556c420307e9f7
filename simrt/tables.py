"""Contact lookup tables: build (with a progress bar), cache by content hash, look up.

The grid is per wheel over (lateral offset from the centred position, roll, yaw); seed
003's default is +-10 mm x +-0.01 rad x +-0.01 rad. Tables are cached as ``.npz`` under
``$SIMRT_CACHE`` (default ``<repo>/.cache/simrt``), keyed by the SHA-256 of the placed
profiles, the wheelset placement, the grid, the patch field table and the format version.
"""

from __future__ import annotations

import hashlib
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from simrt.core import fields as F
from simrt.core import geometry as G
from simrt.core import table as T
from simrt.wheelrail import LEFT, Side, WheelRail

FORMAT = 2  # 2: hills no longer merged (zone_split)
Z_LIFT = 0.02  # wheel height above r0 at which the table is built (m): clear of the rail
CLR_MAX = 0.5e-3  # minima more than this above the deepest are not stored (m)
JUMP_TOL = 2.0e-3  # a slot moving more than this across a cell is not interpolated (m)


@dataclass(frozen=True)
class Grid:
    """Table axes: (first, last, count) for lateral (m), roll (rad), yaw (rad)."""

    lateral: tuple[float, float, int] = (-0.010, 0.010, 41)
    roll: tuple[float, float, int] = (-0.010, 0.010, 41)
    yaw: tuple[float, float, int] = (-0.010, 0.010, 41)

    def array(self) -> np.ndarray:
        rows = []
        for lo, hi, n in (self.lateral, self.roll, self.yaw):
            if n < 2 or hi <= lo:
                raise ValueError(f"table axis ({lo}, {hi}, {n}) needs last > first and >= 2 nodes")
            rows.append([lo, (hi - lo) / (n - 1), n])
        return np.array(rows, dtype=float)

    @property
    def shape(self) -> tuple[int, int, int]:
        return (self.lateral[2], self.roll[2], self.yaw[2])


def cache_dir() -> Path:
    root = Path(__file__).resolve().parents[1]
    return Path(os.environ.get("SIMRT_CACHE", root / ".cache" / "simrt"))


@dataclass
class ContactTable:
    """Lookup table of one wheel/rail side; arrays as the core kernels take them."""

    grid: np.ndarray  # (3, 3)
    table: np.ndarray  # (ny, nroll, nyaw, MAX_PATCHES, N_PATCH)
    count: np.ndarray  # (ny, nroll, nyaw) int64
    y_nom: float
    z_ref: float
    key: str
    build_s: float = 0.0
    cached: bool = False
    prominence: float = 20e-6  # the search's (m), for zone_split

    def lookup(self, pose: np.ndarray, nearest: bool = True) -> np.ndarray | int:
        """Patches at a side-local pose, or T.NO_TABLE (outside) / T.NO_CELL (a cell with a
        contact jump, unless nearest)."""
        out = np.zeros((F.MAX_PATCHES, F.N_PATCH))
        n = T.lookup(self.table, self.count, self.grid, self.y_nom, self.z_ref, JUMP_TOL,
                     pose, out, 0.0, nearest, self.prominence)
        return out[:n].copy() if n >= 0 else n

    def hint(self, pose: np.ndarray) -> tuple[float, float]:
        """Wheel range (m) the search scans in the pose's cell when it has a contact jump."""
        return T.hint(self.table, self.count, self.grid, self.y_nom, pose, T.HINT_MARGIN)

    def interpolated(self, pose: np.ndarray) -> bool:
        """True where the pose's cell interpolates (no contact jump), False on the nearest node."""
        cell = [T._cell(pose[q] - (self.y_nom if a == 0 else 0.0), *self.grid[a, :2],
                        int(self.grid[a, 2])) for a, q in enumerate((F.Q_Y, F.Q_ROLL, F.Q_YAW))]
        if min(c[0] for c in cell) < 0:
            return False
        out = np.zeros((F.MAX_PATCHES, F.N_PATCH))
        (i, ti), (j, tj), (k, tk) = cell
        return T._interp_cell(self.table, self.count, self.grid, i, ti, j, tj, k, tk,
                              pose[F.Q_Z] - self.z_ref, JUMP_TOL, 0.0, out) != T.NO_CELL

    def interpolable_fraction(self) -> float:
        """Share of cells whose corners agree on their slots (the rest use the online search)."""
        c = self.count
        same = np.ones(tuple(s - 1 for s in c.shape), bool)
        for di in (0, 1):
            for dj in (0, 1):
                for dk in (0, 1):
                    same &= (c[di:c.shape[0] - 1 + di, dj:c.shape[1] - 1 + dj,
                               dk:c.shape[2] - 1 + dk] == c[:-1, :-1, :-1])
        return float(same.mean())


def table_key(wr: WheelRail, side: Side, grid: Grid) -> str:
    h = hashlib.sha256(f"simrt-table-{FORMAT}-{F.PATCH_FIELDS!r}".encode())
    h.update(wr.sha256.encode())
    h.update(side.wheel.sha256.encode() + side.rail.sha256.encode())
    h.update(grid.array().tobytes())
    h.update(np.array([Z_LIFT, CLR_MAX]).tobytes())
    return h.hexdigest()


def build(wr: WheelRail, side_id: int = LEFT, grid: Grid | None = None, use_cache: bool = True,
          progress: bool = True) -> ContactTable:
    """Build (or load from the cache) the table of one side of a wheelset."""
    grid = grid or Grid()
    side = wr.side(side_id)
    key = table_key(wr, side, grid)
    path = cache_dir() / f"table-{key[:24]}.npz"
    y_nom = side.b - side.y_rail0
    z_ref = side.r0 + Z_LIFT
    g = grid.array()
    if use_cache and path.is_file():
        with np.load(path) as d:
            if str(d["key"]) == key:
                return ContactTable(g, d["table"], d["count"], y_nom, z_ref, key,
                                    float(d["build_s"]), cached=True,
                                    prominence=wr.prominence)
    ny, nr, nq = grid.shape
    table = np.zeros((ny, nr, nq, F.MAX_PATCHES, F.N_PATCH))
    count = np.zeros((ny, nr, nq), dtype=np.int64)
    work = np.zeros(G.work_size(side.wheel.n))
    tmp = np.zeros((F.MAX_PATCHES, F.N_PATCH))
    pose = np.zeros(F.N_POSE)
    args = side.args()
    t0 = time.perf_counter()
    if progress:
        from rich.progress import Progress

        with Progress(transient=True) as bar:
            task = bar.add_task(f"contact table {ny}x{nr}x{nq}", total=ny)
            for i in range(ny):
                T.build_slice(*args, y_nom, z_ref, g, wr.prominence, CLR_MAX, i, work, tmp,
                              pose, table, count)
                bar.advance(task)
    else:
        for i in range(ny):
            T.build_slice(*args, y_nom, z_ref, g, wr.prominence, CLR_MAX, i, work, tmp, pose,
                          table, count)
    build_s = time.perf_counter() - t0
    if use_cache:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp_path = path.with_suffix(".tmp.npz")
        np.savez(tmp_path, table=table, count=count, key=key, build_s=build_s)
        tmp_path.replace(path)
    return ContactTable(g, table, count, y_nom, z_ref, key, build_s, prominence=wr.prominence)
