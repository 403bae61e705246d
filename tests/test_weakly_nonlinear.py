"""Weakly-nonlinear buckling reference (fem.weakly_nonlinear) against closed forms and FD.

The only typed-in numbers are the paper's quoted values (7.84, 3.59, delta ~ 1.38), used as
loose sanity checks on recomputed quantities; every tight check compares two independent
computations (Airy closed form vs shooting, shooting vs finite differences, the paper's
definitions of c2, c3 vs integration-by-parts identities, the ODE reformulation vs dblquad).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from fem import weakly_nonlinear as wn
from fem import weakly_nonlinear_checks as checks
from postprocess.metrics import observed_orders

DELTAS = np.linspace(0.0, 5.0, 21)


@pytest.fixture(scope="module")
def consts():
    return {float(d): wn.weakly_nonlinear_constants(float(d)) for d in DELTAS}


def test_airy_root_matches_shooting_at_delta0():
    c_airy = wn.greenhill_threshold_airy()
    assert abs(c_airy - 7.84) < 0.005  # the paper's quoted value
    C, S, phi = wn.phi0_shooting(0.0)
    assert abs(C - c_airy) / c_airy < 1e-8
    # the profile too (S.M. eq. phisolnzerodelta)
    assert np.max(np.abs(phi - wn.phi0_airy(S, c_airy))) < 1e-8


def test_c1_shooting_matches_airy_analytic(consts):
    c1_a = wn.c1_airy()
    c1_s = consts[0.0]["c1"]
    assert abs(c1_s - c1_a) / abs(c1_a) < 1e-6
    ec = wn.Ec_over_kappa_airy()
    assert abs(ec - 3.59) < 0.01  # S.M. eq. bucklingdirection, quoted 3.59
    assert abs(consts[0.0]["E_c_over_kappa"] - ec) < 1e-6 * ec


@pytest.mark.parametrize("delta", [0.0, 0.7, 2.5, 5.0])
def test_normalization_and_end_conditions(delta):
    lo = wn.leading_order(delta)
    assert lo.phi(0.0) == pytest.approx(1.0, abs=1e-14)
    assert abs(lo.dphi(0.0)) < 1e-14
    assert abs(lo.phi(1.0)) < 1e-9
    assert abs(lo.end[3]) < 1e-9  # J'(1) = 0: the extra condition closing the shooting
    # the extra unknown m is int_0^1 phi0 (accumulated independently along the way)
    assert lo.m == pytest.approx(lo.end[20], abs=1e-9)
    # first mode: no interior zero
    S = np.linspace(0.0, 1.0, 401)[:-1]
    assert np.all(lo.phi(S) > 0)


@pytest.mark.parametrize("delta", [0.0, 1.0, 4.0])
def test_reformulation_matches_original_double_integral(delta):
    v = checks.verify_reformulation(delta)
    assert v["J_error"] < 1e-9
    assert v["residual"] < 1e-7


def test_c2_c3_positive_and_identities(consts):
    for d, c in consts.items():
        assert c["c2"] > 0, d
        assert c["c3"] > 0, d
        g = c["diagnostics"]
        # c2 = int phi'^2 / C* (integrate L phi0 = 0 against phi0), and c3 by a second route
        assert c["c2"] == pytest.approx(g["c2_energy"], rel=1e-9), d
        assert c["c3"] == pytest.approx(g["c3_alt"], rel=1e-9), d
        assert g["int_W_phi"] == pytest.approx(g["int_U_phi3"], rel=1e-9), d
        assert c["amplitude_coefficient"] == pytest.approx(math.sqrt(c["c2"] / c["c3"]))


def test_c_star_increases_with_delta(consts):
    cs = np.array([consts[float(d)]["C_star"] for d in DELTAS])
    assert np.all(np.diff(cs) > 0)


def test_c1_sign_change_bracketed():
    c_lo = wn.weakly_nonlinear_constants(1.0)
    c_hi = wn.weakly_nonlinear_constants(2.0)
    assert c_lo["c1"] > 0 > c_hi["c1"]
    assert c_lo["E_c_over_kappa"] > 0 > c_hi["E_c_over_kappa"]
    d0 = wn.c1_sign_change((1.0, 2.0), xtol=1e-10)
    assert 1.0 < d0 < 2.0
    assert abs(d0 - 1.38) < 0.01  # the value quoted in the brief
    assert abs(wn.weakly_nonlinear_constants(d0)["c1"]) < 1e-8
    # E_c / kappa0 = 1/c1 blows up with opposite signs either side
    left = wn.weakly_nonlinear_constants(d0 - 1e-4)["E_c_over_kappa"]
    right = wn.weakly_nonlinear_constants(d0 + 1e-4)["E_c_over_kappa"]
    assert left > 1e2 and right < -1e2


@pytest.mark.parametrize("delta", [0.0, 1.0])
def test_fd_converges_to_shooting_at_second_order(delta):
    r = checks.fd_convergence(delta, Ns=(20, 40, 80, 160))
    orders = observed_orders(r["h"], r["error"])
    assert np.all(orders >= 1.8), orders
    assert r["error"][-1] / r["C_ref"] < 1e-4


@pytest.mark.parametrize("delta", [2.0, 5.0])
def test_fd_mode_gives_same_eigenpair_and_c1(delta, consts):
    """The FD eigenvector gives c1 = int a phi0 (trapezium) converging to the shooting c1."""
    c = consts[delta]
    errs = []
    for n in (40, 80, 160):
        C, S, phi = checks.c_star_fd(delta, n, return_mode=True)
        a = (1 - delta) * S + 0.5 * delta * S**2
        errs.append(abs(np.trapezoid(a * phi, S) - c["c1"]))
        assert abs(C - c["C_star"]) / c["C_star"] < 1e-2
    errs = np.array(errs)
    assert np.all(np.log2(errs[:-1] / errs[1:]) >= 1.8), errs


def test_pitchfork_and_unfolding(consts):
    c = consts[0.0]
    dC = 0.3
    roots = wn.amplitude_roots(c, c["C_star"] + dC)
    amp = c["amplitude_coefficient"] * math.sqrt(dC)
    np.testing.assert_allclose(roots, [-amp, 0.0, amp], atol=1e-12)
    assert wn.amplitude_roots(c, c["C_star"] - dC).tolist() == [0.0]
    # below threshold, kappa0 > 0 alone: theta ~ alpha phi0 with alpha < 0 (Y > 0, towards
    # the natural curvature); E beyond E_c = kappa0/c1 flips it
    k0 = 1e-3
    (below,) = wn.amplitude_roots(c, c["C_star"] - dC, kappa0=k0)
    assert below < 0
    (flip,) = wn.amplitude_roots(c, c["C_star"] - dC, kappa0=k0, E=1.01 * k0 * c["E_c_over_kappa"])
    assert flip > 0


def test_table_rows():
    rows = wn.table([0.0, 1.0])
    assert [r["delta"] for r in rows] == [0.0, 1.0]
    assert set(rows[0]) == {
        "delta",
        "C_star",
        "c1",
        "c2",
        "c3",
        "E_c_over_kappa",
        "amplitude_coefficient",
    }
    assert rows[0]["C_star"] == pytest.approx(wn.greenhill_threshold_airy(), rel=1e-10)
    assert all(isinstance(v, float) for r in rows for v in r.values())
