"""A study point's model, built on the worker from its configs (dicts, not pickled arrays)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from simrt.config import resolve, validate
from simrt.core import fields as F
from simrt.validate.dynamics import _cone_like
from simrt.vehicle.model import Model, build
from simrt.vehicle.track_cfg import TrackCfg, Zone, build_track
from simrt.vehicle.vehicle_cfg import Vehicle, VehicleCfg, build_vehicle
from simrt.wheelrail.laws import ContactLaw
from simrt.wheelrail.pair_cfg import WheelRailCfg, wheelrail_from_cfg
from simrt.wheelrail.profile_files import load_profile


def vehicle_of(spec: dict) -> Vehicle:
    """The point's vehicle; with run.cone_tan its wheels are cones of that slope on the
    pair's rail, with run.free_wheelset no in-plane primary stiffness."""
    vpath = Path(spec["vehicle_path"])
    cfg = validate(VehicleCfg, vpath, spec["vehicle"])
    veh = build_vehicle(cfg, vpath)
    if spec.get("wheelrail") is not None:  # wheelrail. keys changed (nominal radius kept)
        wr_path = resolve(vpath, cfg.wheelrail)
        veh.wheelrail_cfg = validate(WheelRailCfg, wr_path, spec["wheelrail"])
        veh.wheelrail = wheelrail_from_cfg(veh.wheelrail_cfg, wr_path)
    run = spec["run"]
    if run.get("cone_tan"):
        rc = veh.wheelrail_cfg.rail
        wr_path = resolve(vpath, cfg.wheelrail)
        rail = load_profile(resolve(wr_path, rc.profile), "rail", rc.flip_y, rc.flip_z)
        veh.wheelrail = _cone_like(veh.wheelrail, rail, run["cone_tan"])
    if run.get("free_wheelset"):
        veh.susp[:, F.S_KX] = 0.0
        veh.susp[:, F.S_KY] = 0.0
    return veh


def track_of(spec: dict, zones: list | None = None) -> tuple[np.ndarray, TrackCfg]:
    """The point's track table and config; zones ({from_m, to_m}) added to its own."""
    tpath = Path(spec["track_path"])
    cfg = validate(TrackCfg, tpath, spec["track"])
    if zones:
        cfg = cfg.model_copy(update={"low_adhesion": list(cfg.low_adhesion)
                                     + [Zone(**z) for z in zones]})
    return build_track(cfg, tpath), cfg


def build_point(spec: dict, speed: float, speed_mode: str = "prescribed",
                law: dict | None = None, zones: list | None = None,
                veh: Vehicle | None = None) -> tuple[Model, np.ndarray]:
    """Model and initial Data of a point at speed (m/s); law: contact-law fields on top of
    the vehicle's [contact]."""
    veh = veh or vehicle_of(spec)
    track, tcfg = track_of(spec, zones)
    run = spec["run"]
    cl = ContactLaw(**{**veh.cfg.contact.model_dump(), **(law or {})})
    return build(veh, track, tcfg.ds_m, dt=run["dt"], method=run["method"],
                 contact=run["contact"], law=cl, speed=speed, speed_mode=speed_mode,
                 contact_stages=run["contact_stages"])
