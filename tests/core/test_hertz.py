import math

import numpy as np
import pytest
from scipy.special import ellipe, ellipk

from simrt.core import hertz as H


@pytest.mark.parametrize("m", [0.0, 1e-6, 0.1, 0.5, 0.9, 0.999, 1 - 1e-9])
def test_elliptic_integrals_match_scipy(m):
    k, e = H.ellip_ke(m)
    assert k == pytest.approx(ellipk(m), rel=1e-13)
    assert e == pytest.approx(ellipe(m), rel=1e-13)


def test_circular_contact_is_classical_hertz():
    es = H.combined_modulus(82e9, 0.28)
    r = 0.46
    a, b, d1 = H.ellipse(1 / (2 * r), 1 / (2 * r), es)
    c = (3 * 1.0 * r / (4 * es)) ** (1 / 3)
    assert a == pytest.approx(c, rel=1e-9) and b == pytest.approx(c, rel=1e-9)
    assert d1 == pytest.approx(c * c / r, rel=1e-9)


# Hertz's m, n coefficients: a = m (3N/(4 E* (A+B)))^(1/3), b = n (...)^(1/3), with
# cos(theta) = |A-B|/(A+B). Classical table values (e.g. Johnson, Contact Mechanics).
@pytest.mark.parametrize("theta,m,n", [(30, 2.731, 0.493), (60, 1.486, 0.717), (90, 1.0, 1.0)])
def test_hertz_m_n_coefficients(theta, m, n):
    ab = 1.0
    th = math.radians(theta)
    a_c, b_c = ab * (1 - math.cos(th)) / 2, ab * (1 + math.cos(th)) / 2
    a, b, _ = H.ellipse(a_c, b_c, 1.0)
    c0 = (3.0 / (4.0 * ab)) ** (1 / 3)
    assert a / c0 == pytest.approx(m, abs=2e-3)
    assert b / c0 == pytest.approx(n, abs=2e-3)


def test_axes_follow_curvature_directions():
    a1, b1, _ = H.ellipse(1.0, 5.0, 1e11)
    a2, b2, _ = H.ellipse(5.0, 1.0, 1e11)
    assert a1 > b1 and a2 < b2
    assert np.isclose(a1, b2) and np.isclose(b1, a2)


def test_tabulated_ellipse_is_the_solved_one():
    # over the whole table (B'/A' from 1.001 to RATIO_MAX, both orientations) and beyond it
    ratios = np.exp(np.linspace(math.log(1.001), math.log(H.RATIO_MAX), 3001))
    worst = 0.0
    for r in list(ratios) + [2 * H.RATIO_MAX]:
        for ac, bc in ((1.0, r), (r, 1.0), (0.3, 0.3 * r)):
            got, want = H.ellipse(ac, bc, 1.1e11), H.ellipse_exact(ac, bc, 1.1e11)
            worst = max(worst, max(abs(g / w - 1) for g, w in zip(got, want, strict=True)))
    assert worst < 1e-10
