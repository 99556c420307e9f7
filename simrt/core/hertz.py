"""Hertz contact: ellipse semi-axes, approach and normal stiffness (numba).

Johnson, Contact Mechanics (1985), section 4.2 / eqs. (3.63)-(3.64): for relative
curvatures A' < B' the ellipse's major semi-axis a lies along A', minor b = a sqrt(1-e^2),
and with p0 = 3N / (2 pi a b) and E* the combined modulus (1/E* = sum (1-nu^2)/E):

    B'/A' = [(a/b)^2 E(e) - K(e)] / [K(e) - E(e)]
    a^3   = 3 N (K - E) / (2 pi E* e^2 A')
    delta = 3 N K / (2 pi a E*)

K, E: complete elliptic integrals of the first and second kind with parameter m = e^2,
computed by the arithmetic-geometric mean (exact to rounding). N = k_h delta^1.5.
``ellipse_exact`` solves for the eccentricity; ``ellipse`` (what the contact kernels call)
reads the same from a table over log(B'/A') in a seventh of the time.
"""

import math

import numpy as np
from numba import njit

AGM_ITER = 12  # the AGM converges quadratically: 12 steps reach 1e-16 for m < 1 - 1e-12


@njit(cache=True)
def ellip_ke(m):
    """Complete elliptic integrals K(m), E(m) of parameter m = e^2 in [0, 1)."""
    a = 1.0
    b = math.sqrt(1.0 - m)
    c = math.sqrt(m)
    s = 0.5 * c * c
    p = 0.5
    for _ in range(AGM_ITER):
        c = 0.5 * (a - b)
        a, b = 0.5 * (a + b), math.sqrt(a * b)
        p *= 2.0
        s += p * c * c
        if abs(c) < 1e-15 * a:
            break  # next terms ~ c^2: below rounding
    k = math.pi / (2.0 * a)
    return k, k * (1.0 - s)


@njit(cache=True)
def _ratio(m):
    """B'/A' as a function of m = e^2 (increasing from 1 at m = 0)."""
    if m < 1e-6:
        # series of [(E/(1-m) - K) / (K - E)] about m = 0: 1 + 3/2 m + ...
        return 1.0 + 1.5 * m + 1.21875 * m * m
    k, e = ellip_ke(m)
    return (e / (1.0 - m) - k) / (k - e)


@njit(cache=True)
def eccentricity(ratio):
    """m = e^2 of the Hertz ellipse for a curvature ratio B'/A' >= 1.

    Newton's method on f(q) = log(R(m)) - log(ratio), q = log(1 - m) = 2 log(b/a), from a
    start q0(log ratio) fitted to the exact inverse (within 3e-4 for B'/A' <= 1e4; Greenwood's
    b/a ~ (A'/B')^(2/3) is its leading term), with the analytic derivatives
    dK/dm = (E - (1-m) K) / (2 m (1-m)), dE/dm = (E - K) / (2 m); 2-3 steps to ~1e-12.
    """
    if ratio <= 1.0 + 1e-9:
        return 0.0
    target = math.log(ratio)
    t = target
    q = t * (((((-3.44321818e-06 * t + 1.17340899e-04) * t - 1.54161848e-03) * t
               + 8.78522685e-03) * t - 1.76272401e-03) * t - 1.33304504)
    for _ in range(40):
        m = 1.0 - math.exp(q)
        if m < 1e-6:
            # circular limit: R ~ 1 + 3/2 m, dR/dm ~ 3/2
            r, dr = _ratio(m), 1.5 + 2.4375 * m
        else:
            k, e = ellip_ke(m)
            om = 1.0 - m
            dk = (e - om * k) / (2.0 * m * om)
            de = (e - k) / (2.0 * m)
            num, den = e / om - k, k - e
            r = num / den
            dnum = de / om + e / (om * om) - dk
            dr = (dnum * den - num * (dk - de)) / (den * den)
        f = math.log(r) - target
        dfdq = dr / r * -(1.0 - m)  # dm/dq = -(1 - m)
        q = min(q - f / dfdq, -1e-15)
        if abs(f) < 1e-6:
            break  # quadratic convergence: this last step lands within ~1e-12
    return 1.0 - math.exp(q)


@njit(cache=True)
def shape(ratio):
    """Shape factors of the Hertz ellipse for B'/A' = ratio >= 1: (K - E)/m, b/a = sqrt(1 - m)
    and K, with m = e^2 from ``eccentricity``."""
    m = eccentricity(ratio)
    if m < 1e-6:
        # circular limit: K - E ~ pi m / 4 (1 + m/8), K ~ pi/2 (1 + m/4)
        return 0.25 * math.pi * (1.0 + 0.125 * m), math.sqrt(1.0 - m), 0.5 * math.pi * (
            1.0 + 0.25 * m)
    kk, ee = ellip_ke(m)
    return (kk - ee) / m, math.sqrt(1.0 - m), kk


@njit(cache=True, inline="always")
def _axes(a_curv, b_curv, e_star, kme_m, ba, kk):
    """(ax, by, delta1) at 1 N from the shape factors: a = (3 (K - E)/m / (2 pi E* A'))^(1/3)
    along the smaller relative curvature, b = a sqrt(1 - m), delta1 = 3 K / (2 pi a E*)."""
    a = (3.0 * kme_m / (2.0 * math.pi * e_star * min(a_curv, b_curv))) ** (1.0 / 3.0)
    b = a * ba
    delta1 = 3.0 * kk / (2.0 * math.pi * a * e_star)
    if a_curv <= b_curv:
        return a, b, delta1
    return b, a, delta1


@njit(cache=True)
def ellipse_exact(a_curv, b_curv, e_star):
    """Unit-load Hertz ellipse: (ax, by, delta1) for N = 1 N, solved (``ellipse`` reads the
    same from a table).

    a_curv, b_curv: relative curvatures A' (rolling direction x) and B' (lateral), 1/m,
    A' = (k_wx + k_rx)/2, B' = (k_wy + k_ry)/2; both must be > 0. e_star: combined
    modulus (Pa). Returns semi-axes along x and y (m) and the approach delta1 (m) at 1 N;
    at load N they scale as N^(1/3), N^(1/3), N^(2/3).
    """
    kme_m, ba, kk = shape(max(a_curv, b_curv) / min(a_curv, b_curv))
    return _axes(a_curv, b_curv, e_star, kme_m, ba, kk)


@njit(cache=True)
def stiffness(a_curv, b_curv, e_star):
    """Hertz normal stiffness k_h (N/m^1.5) with N = k_h delta^1.5."""
    _, _, d1 = ellipse(a_curv, b_curv, e_star)
    return 1.0 / (d1 * math.sqrt(d1))


def combined_modulus(g1, nu1, g2=None, nu2=None):
    """E* (Pa) of two bodies from shear moduli G (Pa) and Poisson ratios."""
    g2 = g1 if g2 is None else g2
    nu2 = nu1 if nu2 is None else nu2
    e1, e2 = 2 * g1 * (1 + nu1), 2 * g2 * (1 + nu2)
    return 1.0 / ((1 - nu1**2) / e1 + (1 - nu2**2) / e2)


# ``ellipse`` from a table over x = log(B'/A'): the shape factors of ``shape`` at TAB_N
# nodes, read back by a 4-point Lagrange cubic; within 1e-10 of ``ellipse_exact``
# (tests/core/test_hertz.py)
RATIO_MAX = 1.0e4  # tabulated up to this ratio of the curvatures; beyond it, solved
TAB_N = 2049
TAB_STEP = math.log(RATIO_MAX) / (TAB_N - 1)


@njit(cache=True)
def _tabulate():
    """Rows (K - E)/m, sqrt(1 - m), K at x = log(ratio) on the table's grid."""
    out = np.empty((3, TAB_N))
    for i in range(TAB_N):
        out[0, i], out[1, i], out[2, i] = shape(math.exp(i * TAB_STEP))
    return out


HERTZ_TABLE = _tabulate()


@njit(cache=True)
def ellipse(a_curv, b_curv, e_star):
    """Unit-load Hertz ellipse: (ax, by, delta1) for N = 1 N.

    a_curv, b_curv: relative curvatures A' (rolling direction x) and B' (lateral), 1/m,
    A' = (k_wx + k_rx)/2, B' = (k_wy + k_ry)/2; both must be > 0. e_star: combined
    modulus (Pa). Returns semi-axes along x and y (m) and the approach delta1 (m) at 1 N;
    at load N they scale as N^(1/3), N^(1/3), N^(2/3). From HERTZ_TABLE up to RATIO_MAX.
    """
    u = math.log(max(a_curv, b_curv) / min(a_curv, b_curv)) / TAB_STEP
    if not u < TAB_N - 1:  # beyond the table (or NaN): solve
        return ellipse_exact(a_curv, b_curv, e_star)
    j = min(max(int(u) - 1, 0), TAB_N - 4)
    u -= j
    w0 = -(u - 1.0) * (u - 2.0) * (u - 3.0) / 6.0
    w1 = u * (u - 2.0) * (u - 3.0) / 2.0
    w2 = -u * (u - 1.0) * (u - 3.0) / 2.0
    w3 = u * (u - 1.0) * (u - 2.0) / 6.0
    t = HERTZ_TABLE
    return _axes(a_curv, b_curv, e_star,
                 w0 * t[0, j] + w1 * t[0, j + 1] + w2 * t[0, j + 2] + w3 * t[0, j + 3],
                 w0 * t[1, j] + w1 * t[1, j + 1] + w2 * t[1, j + 2] + w3 * t[1, j + 3],
                 w0 * t[2, j] + w1 * t[2, j + 1] + w2 * t[2, j + 2] + w3 * t[2, j + 3])
