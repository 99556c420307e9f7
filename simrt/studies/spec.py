"""Study files: a base configuration, a grid or list of changes by dotted key, the metrics.

A study TOML (``config/studies/*.toml``)::

    name = "single_wheelset_map"
    kind = "stability_map"            # a kind of simrt.studies.kinds.KINDS
    metrics = ["critical_speed_m_s"]  # columns kept (default: every metric of the kind)

    [base]
    vehicle = "../vehicles/single_wheelset.toml"
    track = "../../tracks/straight.toml"

    [run]                             # the kind's parameters (SI, unit in the key)
    v_start_m_s = 20.0

    [grid]                            # the product of these values
    "vehicle.contact.mu0" = [0.05, 0.1]
    "run.disturb_mm" = { start = 2.0, stop = 6.0, num = 3 }

    [[cases]]                         # and/or a list of change sets (product with the grid)
    "vehicle.primary.ky_n_m" = 2.0e4

A dotted key starts with ``vehicle.`` (the vehicle TOML), ``wheelrail.`` (the wheel-rail
TOML the vehicle names, e.g. ``wheelrail.rail.inclination``; its nominal radius stays),
``track.`` (the track TOML) or ``run.`` (the kind's parameters); list items by index
(``track.section.0.length_m``). Every
point is validated against the same pydantic models that load the files, before any run:
an unknown key, a value of the wrong type or a grid without points is a ``StudyError`` that
names the study file and the key.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ValidationError

from simrt.config import ROOT, ConfigError, Strict, read_toml, resolve, validate
from simrt.studies.kinds import KINDS, kind_of
from simrt.vehicle.track_cfg import TrackCfg
from simrt.vehicle.vehicle_cfg import VehicleCfg
from simrt.wheelrail.pair_cfg import WheelRailCfg

ROOTS = ("vehicle", "wheelrail", "track", "run")
# the code a run's result depends on (its content hash): the core, the models, the kinds
CODE_DIRS = ("simrt/core", "simrt/wheelrail", "simrt/vehicle", "hil_bridge/can/ecu")
CODE_FILES = ("simrt/config.py", "simrt/validate/dynamics.py", "hil_bridge/can/codec.py",
              "simrt/studies/model.py", "simrt/studies/stability.py",
              "simrt/studies/linear.py", "simrt/studies/ensemble.py", "simrt/studies/wsp.py")


class StudyError(ConfigError):
    """A study that cannot start: bad study file, point or scheduler (exit 2 in the CLI)."""


class Range(Strict):
    """Evenly spaced grid values, stop included (integers when start and stop are)."""

    start: float
    stop: float
    num: int

    def values(self) -> list:
        if self.num < 1:
            return []
        if self.num == 1:
            return [self.start]
        step = (self.stop - self.start) / (self.num - 1)
        out = [self.start + k * step for k in range(self.num)]
        if float(self.start).is_integer() and float(step).is_integer():
            return [int(round(v)) for v in out]
        return out


class Base(Strict):
    vehicle: str
    track: str


class Report(Strict):
    """What the report plots: the map's axes (dotted keys of the grid) and metric."""

    x: str | None = None
    y: str | None = None
    metric: str | None = None


class StudyCfg(Strict):
    name: str
    kind: str
    description: str = ""
    metrics: list[str] | None = None
    base: Base
    run: dict[str, Any] = {}
    grid: dict[str, list[Any] | Range] = {}
    cases: list[dict[str, Any]] = []
    report: Report = Report()
    passes: list[dict[str, Any]] = []  # pass rules {metric, min?, max?} (WSP campaigns)


@dataclass
class Point:
    """One run: its changes (dotted key -> value), the configs they give, its hash."""

    index: int
    changes: dict[str, Any]
    vehicle: dict
    track: dict
    run: dict
    run_id: str = ""
    wheelrail: dict | None = None  # the wheel-rail TOML's dict when a key changes it


@dataclass
class Study:
    path: Path
    cfg: StudyCfg
    vehicle_path: Path
    track_path: Path
    points: list[Point] = field(default_factory=list)
    code_hash: str = ""

    @property
    def keys(self) -> list[str]:
        """Every dotted key any point changes, in file order."""
        return list(dict.fromkeys(k for p in self.points for k in p.changes))

    def spec(self, p: Point) -> dict:
        """What a worker needs to build and run the point (small: paths and dicts)."""
        return {"kind": self.cfg.kind, "run_id": p.run_id, "index": p.index,
                "vehicle_path": str(self.vehicle_path), "track_path": str(self.track_path),
                "vehicle": p.vehicle, "track": p.track, "run": p.run,
                "wheelrail": p.wheelrail}


def set_dotted(tree: dict, key: str, value) -> None:
    """Set tree[a][b][c] = value for key 'a.b.c' (creating tables; digits index lists)."""
    parts = key.split(".")
    node = tree
    for i, part in enumerate(parts):
        last = i == len(parts) - 1
        if isinstance(node, list):
            if not part.isdigit() or int(part) >= len(node):
                raise KeyError(f"{'.'.join(parts[:i])} has {len(node)} items, no item {part}")
            if last:
                node[int(part)] = value
            else:
                node = node[int(part)]
            continue
        if not isinstance(node, dict):
            raise KeyError(f"{'.'.join(parts[:i])} is a value, not a table")
        if last:
            node[part] = value
        else:
            node = node.setdefault(part, {})


def _points(cfg: StudyCfg, where) -> list[dict]:
    """Change sets: the product of the grid's values, times the cases (or either alone)."""
    axes = []
    for key, vals in cfg.grid.items():
        values = vals.values() if isinstance(vals, Range) else list(vals)
        if not values:
            raise StudyError(f"{where}: grid.{key}: no values (the grid has no points)")
        axes.append([(key, v) for v in values])
    grid = [dict(c) for c in itertools.product(*axes)] if axes else [{}]
    cases = cfg.cases or [{}]
    pts = [{**g, **c} for g in grid for c in cases]
    if pts == [{}]:
        raise StudyError(f"{where}: the study has no points: give [grid] values or [[cases]]")
    for k in {k for p in pts for k in p}:
        if k.split(".")[0] not in ROOTS:
            raise StudyError(f"{where}: {k}: a dotted key starts with one of "
                             f"{', '.join(r + '.' for r in ROOTS)}")
    return pts


def _errors(err: ValidationError, root: str, changes: dict, where: str, base: Path) -> str:
    """pydantic's errors as 'file: key: rule', naming the study key that caused each."""
    lines = []
    for e in err.errors():
        loc = ".".join(str(x) for x in e["loc"])
        full = f"{root}.{loc}" if loc else root
        hit = [k for k in changes if k == full or k.startswith(full + ".")
               or full.startswith(k + ".")]
        msg = e["msg"]
        if e["type"] == "extra_forbidden":
            msg = "unknown key (no such field)"
        if hit:
            lines.append(f"{where}: {hit[0]} = {changes[hit[0]]!r}: {full}: {msg}")
        else:  # the base file itself (the study's own [run]: its keys with "run.")
            lines.append(f"{base}: {full if root == 'run' else loc or '<root>'}: {msg}")
    return "\n".join(lines)


def _check(model: type[BaseModel], data: dict, root: str, changes: dict, where: str,
           base: Path):
    try:
        return model.model_validate(data)
    except ValidationError as e:
        raise StudyError(_errors(e, root, changes, where, base)) from None


def _file_hashes(vehicle_path: Path, vehicle: dict, track_path: Path, track: dict,
                 where: str, wheelrail: dict | None = None) -> dict:
    """SHA-256 of every file a point's model reads besides the TOMLs it carries (the
    wheel-rail file's dict when a key changed it, else the file)."""
    files = {}
    wr_path = resolve(vehicle_path, vehicle["wheelrail"])
    files["vehicle.wheelrail"] = wr_path
    if wr_path.is_file():
        wr = wheelrail if wheelrail is not None else read_toml(wr_path)
        for key in ("wheel", "wheel_right", "rail"):
            if isinstance(wr.get(key), dict) and "profile" in wr[key]:
                files[f"{wr_path}: {key}.profile"] = resolve(wr_path, wr[key]["profile"])
    irr = track.get("irregularities") or {}
    if isinstance(irr.get("file"), str):
        files["track.irregularities.file"] = resolve(track_path, irr["file"])
    for k, p in files.items():
        if not p.is_file():
            raise StudyError(f"{where}: {k}: {p}: file not found")
    return {k: hashlib.sha256(p.read_bytes()).hexdigest() for k, p in files.items()}


def _wheelrail_tree(vpath: Path, vehicle: dict, where: str) -> dict:
    """The wheel-rail TOML the vehicle names, as a dict (its profile paths made absolute)."""
    rel = vehicle.get("wheelrail")
    if not isinstance(rel, str):
        raise StudyError(f"{where}: vehicle.wheelrail: a wheel-rail file is needed for "
                         "wheelrail. keys")
    wr_path = resolve(vpath, rel)
    tree = read_toml(wr_path)
    for key in ("wheel", "wheel_right", "rail"):
        if isinstance(tree.get(key), dict) and isinstance(tree[key].get("profile"), str):
            tree[key]["profile"] = str(resolve(wr_path, tree[key]["profile"]))
    return tree


def _check_wheelrail(vpath: Path, vehicle: dict, tree: dict, changes: dict, where: str):
    """The changed wheel-rail dict against WheelRailCfg; its nominal radius must stay (the
    vehicle's body heights are built from the file's)."""
    wr_path = resolve(vpath, vehicle["wheelrail"])
    new = _check(WheelRailCfg, tree, "wheelrail", changes, where, wr_path)
    old = WheelRailCfg.model_validate(_wheelrail_tree(vpath, vehicle, where))
    for side in ("wheel", "wheel_right"):
        a, b = getattr(old, side), getattr(new, side)
        if (a and a.nominal_radius_mm) != (b and b.nominal_radius_mm):
            raise StudyError(f"{where}: wheelrail.{side}.nominal_radius_mm: cannot change "
                             "in a study (the vehicle's heights come from it): use another "
                             "wheel-rail file (vehicle.wheelrail)")
    return new


def code_hash() -> str:
    """SHA-256 over the sources a run's result depends on (CODE_DIRS, CODE_FILES)."""
    h = hashlib.sha256()
    files = sorted({*(f for d in CODE_DIRS for f in (ROOT / d).rglob("*.py")),
                    *(ROOT / f for f in CODE_FILES if (ROOT / f).is_file())})
    for f in files:
        h.update(f.relative_to(ROOT).as_posix().encode())
        h.update(f.read_bytes())
    return h.hexdigest()


def run_id(kind: str, p: Point, files: dict, code: str) -> str:
    """The content hash of a run's inputs: kind, configs, the files they read, the code."""
    blob = json.dumps({"kind": kind, "vehicle": p.vehicle, "track": p.track, "run": p.run,
                       "wheelrail": p.wheelrail, "files": files, "code": code},
                      sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:20]


def load_study(path) -> Study:
    """Read and check a study: every point validated and hashed, nothing run."""
    path = Path(path)
    cfg = validate(StudyCfg, path, read_toml(path))
    kind = kind_of(cfg.kind)
    if kind is None:
        raise StudyError(f"{path}: kind: {cfg.kind!r} is not one of {', '.join(KINDS)}")
    vpath, tpath = resolve(path, cfg.base.vehicle), resolve(path, cfg.base.track)
    vbase, tbase = read_toml(vpath), read_toml(tpath)
    bad = [m for m in cfg.metrics or [] if m not in kind.metrics]
    if bad:
        raise StudyError(f"{path}: metrics: {', '.join(bad)} not metrics of {cfg.kind} "
                         f"({', '.join(kind.metrics)})")
    for ax in ("x", "y"):
        key = getattr(cfg.report, ax)
        if key is not None and key not in cfg.grid and not any(key in c for c in cfg.cases):
            raise StudyError(f"{path}: report.{ax}: {key} is not a key of the grid or cases")
    if cfg.report.metric is not None and cfg.report.metric not in kind.metrics:
        raise StudyError(f"{path}: report.metric: {cfg.report.metric} is not a metric of "
                         f"{cfg.kind}")
    for i, rule in enumerate(cfg.passes):
        if rule.get("metric") not in kind.metrics or not set(rule) <= {"metric", "min", "max"}:
            raise StudyError(f"{path}: passes[{i}]: want {{metric, min?, max?}} with a metric "
                             f"of {cfg.kind}, got {rule}")
    study = Study(path, cfg, vpath, tpath, code_hash=code_hash())
    _check(kind.params, cfg.run, "run", {}, f"{path}: [run]", path)
    for i, changes in enumerate(_points(cfg, path)):
        where = f"{path}: point {i}"
        trees = {"vehicle": copy.deepcopy(vbase), "track": copy.deepcopy(tbase),
                 "run": copy.deepcopy(cfg.run)}
        # the vehicle's changes first: they may name another wheel-rail file
        order = sorted(changes, key=lambda k: k.split(".")[0] == "wheelrail")
        for key in order:
            root, _, rest = key.partition(".")
            if not rest:
                raise StudyError(f"{where}: {key}: give a key inside {root}")
            if root == "wheelrail" and "wheelrail" not in trees:
                trees["wheelrail"] = _wheelrail_tree(vpath, trees["vehicle"], where)
            try:
                set_dotted(trees[root], rest, changes[key])
            except KeyError as e:
                raise StudyError(f"{where}: {key}: {e.args[0]}") from None
        _check(VehicleCfg, trees["vehicle"], "vehicle", changes, where, vpath)
        wr = trees.get("wheelrail")
        if wr is not None:
            _check_wheelrail(vpath, trees["vehicle"], wr, changes, where)
        _check(TrackCfg, trees["track"], "track", changes, where, tpath)
        params = _check(kind.params, trees["run"], "run", changes, where, path)
        p = Point(i, changes, trees["vehicle"], trees["track"], params.model_dump(),
                  wheelrail=wr)
        files = _file_hashes(vpath, p.vehicle, tpath, p.track, where, wr)
        p.run_id = run_id(cfg.kind, p, files, study.code_hash)
        study.points.append(p)
    return study
