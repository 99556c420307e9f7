"""The fixed step's stability limit of a model: the linearised model's eigenvalues at a
state against the integrator's stability region.

An explicit Runge-Kutta step multiplies a mode of eigenvalue lambda by R(h lambda), R the
method's stability function R(z) = 1 + z b^T (I - z A)^-1 1 (RK4: 1 + z + z^2/2 + z^3/6 +
z^4/24); the step h is stable for that mode while |R(h lambda)| <= 1. The limit is the
largest h stable for every mode, found along each eigenvalue's ray by bisection (RK4 on the
negative real axis: h |lambda| = 2.785; on the imaginary axis: 2.828). The wheel-rail
contact stiffness sets it (the wheelsets' vertical and roll modes on their Hertz springs).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from simrt.core import fields as F
from simrt.core.dynamics import deriv
from simrt.core.integrate import TABLEAUS
from simrt.vehicle.model import _pure


@dataclass(frozen=True)
class StepLimit:
    """The stable step (s), the eigenvalue that sets it (1/s) and that mode's largest state."""

    dt_max: float
    eigenvalue: complex
    state: str

    @property
    def rad_s(self) -> float:
        return abs(self.eigenvalue)


def stability_function(method: int, z: np.ndarray) -> np.ndarray:
    """R(z) of the integrator (fields' M_METHOD code) at complex z."""
    a, b = TABLEAUS[method]
    s = b.shape[0]
    a = np.vstack([a, np.zeros((s - a.shape[0], a.shape[1]))]) if a.shape[0] < s else a
    a = np.hstack([a, np.zeros((s, s - a.shape[1]))]) if a.shape[1] < s else a
    out = np.empty(z.shape, complex)
    one = np.ones(s)
    for k, zk in np.ndenumerate(z):
        out[k] = 1 + zk * b @ np.linalg.solve(np.eye(s) - zk * a, one)
    return out


def _ray_limit(method: int, lam: complex, h_hi: float) -> float:
    """Largest h <= h_hi with |R(h lam)| <= 1 along the ray (bisection from 0)."""
    if abs(stability_function(method, np.array([h_hi * lam]))[0]) <= 1.0 + 1e-12:
        return h_hi
    lo, hi = 0.0, h_hi
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if abs(stability_function(method, np.array([mid * lam]))[0]) <= 1.0 + 1e-12:
            lo = mid
        else:
            hi = mid
    return lo


def step_limit(model, d: np.ndarray, eps: float = 1e-7) -> StepLimit:
    """The model's stable step at Data d's state (d unchanged, the wear accumulators too):
    the Jacobian of the derivative by central differences, every state."""
    adr = model.adr
    xo, dxo, n = int(adr[F.A_STATE]), int(adr[F.A_DERIV]), int(adr[F.A_N_STATE])
    w = d.copy()  # the derivative writes outputs (and wear) at stage 0: on a copy
    x = w[xo:xo + n]
    x0 = x.copy()
    jac = np.zeros((n, n))
    # every evaluation searches (a function of the state only), with the creep modes as the
    # run integrates them (bounded to its step unless the law says "explicit")
    with _pure(model, raw=False):
        for i in range(n):
            h = eps * max(1.0, abs(x0[i]))
            x[i] = x0[i] + h
            deriv(model.M, w, xo, dxo, 0)
            up = w[dxo:dxo + n].copy()
            x[i] = x0[i] - h
            deriv(model.M, w, xo, dxo, 0)
            jac[:, i] = (up - w[dxo:dxo + n]) / (2 * h)
            x[i] = x0[i]
    lam, vec = np.linalg.eig(jac)
    method = int(model.M.scal[F.M_METHOD])
    best, which = np.inf, 0
    for k, lk in enumerate(lam):
        if abs(lk) < 1e-9 or lk.real > 0:  # neutral or unstable in itself: no step limit
            continue
        h = _ray_limit(method, lk, min(best, 10.0 / abs(lk)))
        if h < best:
            best, which = h, k
    names = model.layout.state_names
    return StepLimit(float(best), complex(lam[which]),
                     names[int(np.argmax(np.abs(vec[:, which])))] if np.isfinite(best) else "")
