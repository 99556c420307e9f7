"""A wheelset on a track (``config/wheelrail/*.toml``): validated config -> ``WheelRail``.

Lengths carry their unit in the key (``_mm``, ``_rad``); the placement built from them is SI.
"""

from __future__ import annotations

from typing import Annotated

from pydantic import Field, field_validator, model_validator

from simrt.config import ConfigError, Strict, parse_ratio, read_toml, resolve, validate
from simrt.wheelrail.placement import WheelRail
from simrt.wheelrail.profile_files import ProfileError, load_profile
from simrt.wheelrail.table_cache import Grid


class ProfileCfg(Strict):
    profile: str
    flip_y: bool = False
    flip_z: bool = False


class WheelCfg(ProfileCfg):
    nominal_radius_mm: Annotated[float, Field(gt=150, lt=800)]
    flange_back_pos_mm: float = -70.0


class RailCfg(ProfileCfg):
    inclination: float = Field(default=1 / 40, description="rotation applied to the rail file")

    @field_validator("inclination", mode="before")
    @classmethod
    def _ratio(cls, v):
        r = parse_ratio(v)
        if abs(r) > 0.2:
            raise ValueError(f"inclination {r:g} is outside +-0.2 (1:5)")
        return r


class TrackCfg(Strict):
    gauge_mm: Annotated[float, Field(gt=900, lt=1800)] = 1435.0
    gauge_height_mm: Annotated[float, Field(gt=0, lt=30)] = 14.0


class WheelsetCfg(Strict):
    flange_back_distance_mm: Annotated[float, Field(gt=800, lt=1700)] = 1360.0


class Axis(Strict):
    first: float
    last: float
    n: Annotated[int, Field(ge=2, le=401)]

    @model_validator(mode="after")
    def _increasing(self):
        if not self.last > self.first:
            raise ValueError(f"last ({self.last:g}) must exceed first ({self.first:g})")
        return self


class TableCfg(Strict):
    lateral_mm: Axis = Axis(first=-10, last=10, n=41)
    roll_rad: Axis = Axis(first=-0.01, last=0.01, n=41)
    yaw_rad: Axis = Axis(first=-0.01, last=0.01, n=41)

    def grid(self) -> Grid:
        a = self.lateral_mm
        return Grid((a.first * 1e-3, a.last * 1e-3, a.n),
                    (self.roll_rad.first, self.roll_rad.last, self.roll_rad.n),
                    (self.yaw_rad.first, self.yaw_rad.last, self.yaw_rad.n))


class SearchCfg(Strict):
    step_mm: Annotated[float, Field(gt=0.005, le=1.0)] = 0.1
    smooth_um: Annotated[float, Field(ge=0, le=100)] = 1.0
    max_angle_deg: Annotated[float, Field(gt=30, lt=89.9)] = 80.0
    prominence_mm: Annotated[float, Field(ge=0, le=1)] = 0.02
    centroid: bool = True


class WheelRailCfg(Strict):
    """A wheelset on a track: ``config/wheelrail/*.toml``."""

    name: str = ""
    wheel: WheelCfg
    wheel_right: WheelCfg | None = None
    rail: RailCfg
    track: TrackCfg = TrackCfg()
    wheelset: WheelsetCfg = WheelsetCfg()
    table: TableCfg = TableCfg()
    search: SearchCfg = SearchCfg()


def load_wheelrail(path, **overrides) -> tuple[WheelRail, WheelRailCfg]:
    """Read a wheel-rail TOML and build the placed wheelset."""
    cfg = validate(WheelRailCfg, path, read_toml(path))
    return wheelrail_from_cfg(cfg, path, **overrides), cfg


def wheelrail_from_cfg(cfg: WheelRailCfg, path, **overrides) -> WheelRail:
    def prof(c: ProfileCfg, kind: str, key: str):
        try:
            return load_profile(resolve(path, c.profile), kind, c.flip_y, c.flip_z)
        except ProfileError as e:
            raise ConfigError(f"{path}: {key}.profile: {e}") from None

    wl = prof(cfg.wheel, "wheel", "wheel")
    wrt = cfg.wheel_right or cfg.wheel
    wright = prof(wrt, "wheel", "wheel_right") if cfg.wheel_right else None
    if wrt.flange_back_pos_mm != cfg.wheel.flange_back_pos_mm:
        raise ConfigError(f"{path}: wheel_right.flange_back_pos_mm: must equal "
                          "wheel.flange_back_pos_mm (one placement per wheelset)")
    kw = dict(
        r0=cfg.wheel.nominal_radius_mm * 1e-3, gauge=cfg.track.gauge_mm * 1e-3,
        inclination=cfg.rail.inclination,
        flange_back_distance=cfg.wheelset.flange_back_distance_mm * 1e-3,
        flange_back_pos=cfg.wheel.flange_back_pos_mm * 1e-3, wheel_right=wright,
        r0_right=wrt.nominal_radius_mm * 1e-3, gauge_height=cfg.track.gauge_height_mm * 1e-3,
        step_mm=cfg.search.step_mm, smooth_um=cfg.search.smooth_um,
        max_angle_deg=cfg.search.max_angle_deg, prominence=cfg.search.prominence_mm * 1e-3,
        centroid=cfg.search.centroid)
    kw.update(overrides)
    rail = prof(cfg.rail, "rail", "rail")
    try:
        return WheelRail(wl, rail, **kw)
    except (ProfileError, ValueError) as e:
        key = next((k for hint, k in _PLACEMENT_KEYS if hint in str(e)), "placement")
        raise ConfigError(f"{path}: {key}: {e}") from None


# the key behind each of the placement's checks (simrt.wheelrail.placement), by its message
_PLACEMENT_KEYS = (("nominal rolling circle", "wheel.flange_back_pos_mm"),
                   ("cannot place the gauge", "track.gauge_height_mm (rail.profile)"))
