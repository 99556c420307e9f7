"""Creep-stiff modes bounded to the step: the Jacobi solver, the bound function, and the
scaling of a wheelset's accelerations on its fast modes only."""

import numpy as np
import pytest

from simrt.core import fields as F
from simrt.core import stiff as SF

N = SF.N


def test_jacobi_matches_numpy_on_badly_scaled_matrices():
    rng = np.random.default_rng(1)
    for _ in range(5):
        g = rng.normal(size=(N, 4)) * np.array([1, 1e-2, 1, 1e3, 1, 1, 10])[:, None]
        a = g @ g.T
        w, v = a.ravel().copy(), np.zeros(N * N)
        SF.jacobi(w, v)
        lam, vec = np.diag(w.reshape(N, N)), v.reshape(N, N)
        scale = np.abs(lam).max()
        assert np.sort(lam) == pytest.approx(np.linalg.eigvalsh(a), abs=1e-13 * scale)
        assert vec @ np.diag(lam) @ vec.T == pytest.approx(a, abs=1e-13 * np.abs(a).max())
        assert vec.T @ vec == pytest.approx(np.eye(N), abs=1e-13)


def test_bound_is_identity_to_z0_then_rises_smoothly_below_z_max():
    z = np.linspace(0.0, 50.0, 20001)
    s = np.array([SF.sat(x) for x in z])
    assert np.all(s[z <= SF.Z0] == z[z <= SF.Z0])
    assert np.all(np.diff(s) >= 0) and s.max() <= SF.Z_MAX < 2.785
    slope = np.diff(s) / np.diff(z)
    assert slope[np.searchsorted(z, SF.Z0)] == pytest.approx(1.0, abs=1e-2)  # C1 at Z0


M7 = (1800.0, 1800.0, 1800.0, 1100.0, 110.0, 1100.0, 400.0)  # kg, kg m2; a track mass


def _bound(acc, md, ref):
    acc = np.asarray(acc, dtype=float).copy()
    SF.bound(acc, md, M7, np.asarray(ref, dtype=float))
    return acc


def _rows(*terms):
    """A wheel's damping terms (rate, direction) as stiff.wheel_damp writes them."""
    rows = np.zeros(F.N_DAMP)
    rows[0] = len(terms)
    for k, (rate, g) in enumerate(terms):
        rows[1 + (N + 1) * k] = rate
        rows[2 + (N + 1) * k:2 + (N + 1) * k + N] = g
    return rows


def test_only_the_fast_mode_is_scaled_and_rolling_is_left_alone():
    """One longitudinal patch 0.46 m below the axle (its mode couples x and the spin) and a
    lateral one (y, roll and the track mass)."""
    h = 5e-4
    gx = np.array([1.0, 0, 0, 0, -0.46, 0, 0])
    gt = np.array([0, 1.0, 0, 0.46, 0, 0, -1.0])
    d_rate = 2e7  # N s/m: a linear creep slope at about 1 m/s
    md = np.zeros(F.N_MODES)
    SF.modes(_rows((d_rate, gx)), _rows((d_rate, gt)), md, M7, h)
    m = np.array(M7)
    assert md[0] == 1.0
    ref = np.array([0, 0, 0, 0, -2.0, 0, 0])  # rolling while braking: the spin's vdot / r0
    for g in (gx, gt):
        lam = d_rate * (g ** 2 / m).sum()  # the mode's eigenvalue (1/s)
        assert h * lam > SF.Z0
        # an acceleration along the mode's direction (M^-1 g) is scaled by sat(z) / z
        along = g / m
        got = _bound(along + ref, md, ref) - ref
        assert got == pytest.approx(along * SF.sat(h * lam) / (h * lam), rel=1e-12)
    # rolling (x with the spin at x / r: no slip changes) and the other directions are kept
    for keep in (np.array([0.3, 0, 0, 0, 0.3 / 0.46, 0, 0]),
                 np.array([0, 1.0, 0.2, 0, 0, -1, 1.0]), np.array([0, 0, 1.0, 0, 0, 0, 0])):
        assert np.abs(keep @ gx) + np.abs(keep @ gt) < 1e-12  # slips unchanged
        assert _bound(keep + ref, md, ref) - ref == pytest.approx(keep, abs=1e-12)


def test_a_slow_wheelset_is_not_touched():
    g = np.array([1.0, 0, 0, 0, -0.46, 0, 0])
    md = np.zeros(F.N_MODES)
    SF.modes(_rows((1e5, g)), _rows((1e5, g)), md, M7, 5e-4)  # about 300 m/s
    assert md[0] == 0.0


def test_a_rigid_track_leaves_the_track_velocity_out():
    """Track mass 0 (a rigid track): the lateral slip's rail term has nothing to move, so
    the modes are those of the wheelset alone."""
    rigid = M7[:6] + (0.0,)
    gt = np.array([0, 1.0, 0, 0.46, 0, 0, -1.0])
    got, alone = np.zeros(F.N_MODES), np.zeros(F.N_MODES)
    SF.modes(_rows((2e7, gt)), _rows(), got, rigid, 5e-4)
    SF.modes(_rows((2e7, np.where(np.arange(N) == 6, 0.0, gt))), _rows(), alone, rigid, 5e-4)
    assert got[0] == alone[0] == 1.0
    acc, ref = np.array([0.1, 2.0, 0.3, -1.0, 0.5, 0.6, 0.0]), np.zeros(N)
    a1, a2 = acc.copy(), acc.copy()
    SF.bound(a1, got, rigid, ref)
    SF.bound(a2, alone, rigid, ref)
    assert a1 == pytest.approx(a2, rel=1e-12) and a1[6] == 0.0
    assert not np.allclose(a1, acc)  # the lateral mode was scaled
