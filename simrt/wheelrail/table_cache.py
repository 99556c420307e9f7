"""Contact lookup tables: build (with a progress bar), cache by content hash, look up.

The grid is per wheel over (lateral offset from the centred position, roll, yaw); seed
003's default is +-10 mm x +-0.01 rad x +-0.01 rad. After the nodes, every cell is checked
against the search at its centre and face centres (CELL_TOL, ``simrt.core.table``): only
cells that pass interpolate, the rest (a contact jump inside) go to the search, over a
3 mm local window in the cells where the build found it gives the whole wheel's answer.
Tables are cached as ``.npz`` under ``$SIMRT_CACHE`` (default ``<repo>/.cache/simrt``),
keyed by the SHA-256 of the placed profiles, the wheelset placement, the grid, the patch
field table, the cell tolerances, the format version and the source of the kernels that
compute them.
"""

from __future__ import annotations

import hashlib
import os
import time
from dataclasses import dataclass

import numpy as np
from rich.progress import Progress

from simrt.cache import core_files, source_hash, tables_dir
from simrt.core import fields as F
from simrt.core import geometry as G
from simrt.core import table as T
from simrt.wheelrail.placement import LEFT, Side, WheelRail

FORMAT = 4  # 2: hills no longer merged (zone_split); 3: cells checked at build; 4: LOCAL cells
Z_LIFT = 0.02  # wheel height above r0 at which the table is built (m): clear of the rail
CLR_MAX = 0.5e-3  # minima more than this above the deepest are not stored (m)
# a cell interpolates if at its centre and face centres every slot is within these of the
# search: wheel position (m), gap (m), contact angle (rad)
CELL_TOL = (0.5e-3, 1.0e-6, 2.0e-3)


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


@dataclass
class ContactTable:
    """Lookup table of one wheel/rail side; arrays as the core kernels take them."""

    grid: np.ndarray  # (3, 3)
    table: np.ndarray  # (ny, nroll, nyaw, MAX_PATCHES, N_PATCH)
    count: np.ndarray  # (ny, nroll, nyaw) int64
    cells: np.ndarray  # (ny - 1, nroll - 1, nyaw - 1) int64: T.INTERP, T.LOCAL or 0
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
        n = T.lookup(self.table, self.count, self.cells, self.grid, self.y_nom, self.z_ref,
                     pose, out, 0.0, nearest, self.prominence)
        return out[:n].copy() if n >= 0 else n

    def hint(self, pose: np.ndarray) -> tuple[float, float]:
        """Wheel range (m) the search scans in the pose's cell when it has a contact jump."""
        return T.hint(self.table, self.count, self.cells, self.grid, self.y_nom, self.z_ref,
                      pose, T.HINT_MARGIN)

    def interpolated(self, pose: np.ndarray) -> bool:
        """True where the pose's cell interpolates, False where it has a contact jump or is
        outside the grid."""
        i, _, j, _, k, _ = T._where(self.grid, self.y_nom, pose)
        return min(i, j, k) >= 0 and bool(self.cells[i, j, k] == T.INTERP)

    def interpolable_fraction(self) -> float:
        """Share of cells that interpolate (the rest: nearest node or online search)."""
        return float((self.cells == T.INTERP).mean())


def table_key(wr: WheelRail, side: Side, grid: Grid) -> str:
    h = hashlib.sha256(f"simrt-table-{FORMAT}-{F.PATCH_FIELDS!r}".encode())
    h.update(source_hash(core_files()).encode())  # the kernels its values come from
    h.update(wr.sha256.encode())
    h.update(side.wheel.sha256.encode() + side.rail.sha256.encode())
    h.update(grid.array().tobytes())
    h.update(np.array([Z_LIFT, CLR_MAX, *CELL_TOL]).tobytes())
    return h.hexdigest()


def build(wr: WheelRail, side_id: int = LEFT, grid: Grid | None = None, use_cache: bool = True,
          progress: bool = True) -> ContactTable:
    """Build (or load from the cache) the table of one side of a wheelset."""
    grid = grid or Grid()
    side = wr.side(side_id)
    key = table_key(wr, side, grid)
    path = tables_dir() / f"table-{key[:24]}.npz"
    y_nom = side.b - side.y_rail0
    z_ref = side.r0 + Z_LIFT
    g = grid.array()
    if use_cache and path.is_file():
        with np.load(path) as d:
            if str(d["key"]) == key:
                return ContactTable(g, d["table"], d["count"], d["cells"], y_nom, z_ref, key,
                                    float(d["build_s"]), cached=True,
                                    prominence=wr.prominence)
    ny, nr, nq = grid.shape
    table = np.zeros((ny, nr, nq, F.MAX_PATCHES, F.N_PATCH))
    count = np.zeros((ny, nr, nq), dtype=np.int64)
    cells = np.zeros((ny - 1, nr - 1, nq - 1), dtype=np.int64)
    work = np.zeros(G.work_size(side.wheel.n))
    tmp, out = np.zeros((F.MAX_PATCHES, F.N_PATCH)), np.zeros((F.MAX_PATCHES, F.N_PATCH))
    pose = np.zeros(F.N_POSE)
    args = (side.pair(), y_nom, z_ref, g, wr.prominence, CLR_MAX)
    tol = np.array(CELL_TOL)
    # the nodes slice by slice, then the cells (each needs its two slices of nodes)
    jobs = [lambda i=i: T.build_slice(*args, i, work, tmp, pose, table, count)
            for i in range(ny)]
    jobs += [lambda i=i: T.check_slice(*args, tol, i, work, tmp, out, pose, table, count, cells)
             for i in range(ny - 1)]
    t0 = time.perf_counter()
    if progress:
        with Progress(transient=True) as bar:
            task = bar.add_task(f"contact table {ny}x{nr}x{nq}", total=len(jobs))
            for job in jobs:
                job()
                bar.advance(task)
    else:
        for job in jobs:
            job()
    build_s = time.perf_counter() - t0
    if use_cache:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp_path = path.with_suffix(f".{os.getpid()}.tmp.npz")  # builders in parallel
        np.savez(tmp_path, table=table, count=count, cells=cells, key=key, build_s=build_s)
        tmp_path.replace(path)
    return ContactTable(g, table, count, cells, y_nom, z_ref, key, build_s,
                        prominence=wr.prominence)
