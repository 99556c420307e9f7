"""The study kinds: each a parameter model (the study's ``[run]``), its metrics and the
function a worker calls for one point (``module:function``, imported on the worker).

Only pydantic here: the kinds' parameters and metrics, nothing that compiles kernels.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated, Literal

from pydantic import Field, model_validator

from simrt.config import Strict

Pos = Annotated[float, Field(gt=0)]
NonNeg = Annotated[float, Field(ge=0)]


class Common(Strict):
    """Every kind's model settings. cone_tan: conical wheels of this slope (tan) replace the
    pair's wheel profiles on its rail (a cone's EN 15302 equivalent conicity is its slope)."""

    dt: Annotated[float, Field(gt=0, le=5e-3)] = 5e-4
    method: Literal["rk4", "dopri5"] = "rk4"
    contact: Literal["table", "online"] = "table"
    contact_stages: Literal["moved", "every", "first"] = "moved"
    cone_tan: Annotated[float, Field(gt=0, lt=1)] | None = None
    free_wheelset: bool = False  # zero the primary's in-plane stiffness (Klingel's case)
    artefacts: bool = True  # per-run plot under runs/<run_id>/
    record_mcap: bool = False  # the run's trace as runs/<run_id>/run.mcap (time-domain kinds)


class StabilityParams(Common):
    """Ramp-down nonlinear critical speed (``validate.dynamics.ramp_down``)."""

    v_start_m_s: Pos = 20.0
    v_end_m_s: Pos = 1.0
    decel_m_s2: Pos = 0.5
    hold_s: NonNeg = 3.0
    disturb_mm: float = 5.0
    record_dt_s: Annotated[float, Field(gt=0, le=0.05)] = 0.01
    window_s: Pos = 1.0
    fall: Annotated[float, Field(gt=0, lt=1)] = 0.5

    @model_validator(mode="after")
    def _ramp(self):
        if self.v_end_m_s >= self.v_start_m_s:
            raise ValueError("v_end_m_s must be below v_start_m_s")
        return self


class LinearParams(Common):
    """Eigenvalues of the model linearised about its steady state at each speed."""

    contact: Literal["table", "online"] = "online"
    v_min_m_s: Pos = 2.0
    v_max_m_s: Pos = 40.0
    n_speeds: Annotated[int, Field(ge=2, le=400)] = 20
    eps: Annotated[float, Field(gt=0, le=1e-3)] = 1e-6  # relative perturbation of a state

    @model_validator(mode="after")
    def _speeds(self):
        if self.v_max_m_s <= self.v_min_m_s:
            raise ValueError("v_max_m_s must exceed v_min_m_s")
        return self


class EnsembleParams(Common):
    """One run of an ensemble: constant speed over a track, statistics of its signals."""

    speed_m_s: Pos = 10.0
    duration_s: Pos = 10.0
    skip_s: NonNeg = 1.0  # transient left out of the statistics
    disturb_mm: float = 0.0
    record_dt_s: Annotated[float, Field(gt=0, le=0.05)] = 0.005


class WspParams(Common):
    """One braking run closed with the reference WSP (``studies.wsp_offline``), and the
    same demand on dry rail (no zone) for reference."""

    contact: Literal["table", "online"] = "table"
    dt: Annotated[float, Field(gt=0, le=5e-3)] = 5e-4
    speed_kmh: Pos = 120.0
    brake_bar: Annotated[float, Field(gt=0, le=10)] = 5.0
    adh_mu_low: Annotated[float, Field(gt=0, le=1)] = 0.05
    adh_e_rec_j: NonNeg = 0.0  # 0: no recovery
    zone_from_m: NonNeg = 20.0
    zone_length_m: Pos = 200.0
    duration_s: Pos = 120.0
    wsp: bool = True
    cycle_s: Annotated[float, Field(gt=0, le=0.1)] = 0.01


@dataclass(frozen=True)
class Kind:
    name: str
    params: type[Common]
    metrics: tuple[str, ...]
    runner: str  # module:function(spec, out_dir) -> metrics dict
    doc: str


STATS = ("mean", "std", "max", "q99_85_abs")  # simrt.record.compare's, as columns
SIGNALS = ("Y_N", "Q_N", "YQ", "ay_m_s2")

KINDS = {k.name: k for k in (
    Kind("stability_map", StabilityParams,
         ("critical_speed_m_s", "limit_cycle_amp_mm", "hunting_hz", "bound", "sim_status"),
         "simrt.studies.stability:run_point",
         "nonlinear critical speed by the ramp-down method, per grid point"),
    Kind("linear", LinearParams,
         ("linear_critical_speed_m_s", "hunting_hz_at_critical", "hunting_hz_at_v_min",
          "hunting_damping_at_v_min", "klingel_hz_at_v_min", "residual_max",
          "body_modes_at_v_min"),
         "simrt.studies.linear:run_point",
         "eigenvalues of the linearised model against speed: root locus, critical speed"),
    Kind("ensemble", EnsembleParams,
         tuple(f"{s}_{t}" for s in SIGNALS for t in STATS) + ("ws_y_q99_85_abs_mm",
                                                              "sim_status"),
         "simrt.studies.ensemble:run_point",
         "Monte Carlo over irregularity seeds or disturbances: statistics per run and "
         "across the ensemble"),
    Kind("wsp", WspParams,
         ("stopping_distance_m", "dry_stopping_distance_m", "extension_vs_dry_pct",
          "ideal_stopping_distance_m", "extension_vs_ideal_pct", "slide_time_s", "max_slip",
          "vent_time_s", "hold_time_s", "air_use_proxy", "stopped"),
         "simrt.studies.wsp:run_point",
         "WSP campaign (EN 15595-style): each case closed with the reference WSP"),
)}


def kind_of(name: str) -> Kind | None:
    return KINDS.get(name)
