"""fem.continuation: branches, folds, stability flags, and the weakly-nonlinear pitchfork.

The weakly-nonlinear constants come from the independent shooting code (fem.weakly_nonlinear);
amplitude alpha = theta(0) (phi0(0) = 1).
"""

from fem.petsc_init import PETSc  # noqa: F401  (starts PETSc before dolfinx imports it)

import numpy as np
import pytest

from fem.continuation import LoadPath, equilibrium, trace
from fem.problem import RodProblem
from fem.stability import linear_buckling, stability
from fem.static import StaticSystem, straight_cantilever
from fem.weakly_nonlinear import amplitude_roots, weakly_nonlinear_constants

DELTA = 0.1
KAPPA = 1e-3


@pytest.fixture(scope="module")
def wnl():
    return weakly_nonlinear_constants(DELTA)


@pytest.fixture(scope="module")
def imperfect():
    return StaticSystem(straight_cantilever(DELTA, KAPPA), 32)


@pytest.fixture(scope="module")
def connected(imperfect):
    path = LoadPath("C")
    q = equilibrium(imperfect, path, 0.0)
    return trace(imperfect, path, q, 0.0, 10.0, ds=0.05, ds_max=0.1, keep_states=True)


def test_load_paths():
    om = LoadPath("Omega", E0=0.4, k=0.08)
    assert om.loads(10.0) == pytest.approx((8.0, 0.4))
    assert om.dloads(10.0) == pytest.approx((1.6, 0.0))
    assert LoadPath("E", C0=3.0).loads(2.0) == (3.0, 2.0)
    with pytest.raises(ValueError):
        LoadPath("X")


def test_connected_branch_is_stable_and_smooth(connected, wnl):
    """The imperfect pitchfork's connected branch: stable throughout, no fold, no bifurcation,
    one sign of theta(0) (step control must not let the corrector jump to the other branch)."""
    b = connected
    assert b.points[-1].p == pytest.approx(10.0)
    assert all(pt.stable for pt in b.points)
    assert not b.events
    th = b.column("theta0")
    assert np.all(th < 0)  # sign(alpha) = -sign(kappa0 - c1 E) with E = 0
    assert np.all(np.diff(th) < 0)
    assert th[-1] < -1.0
    p = b.column("p")
    assert np.all(np.diff(p) > 0)
    # step size adapted: small steps near the onset, larger far from it
    ds = b.column("ds")[1:]
    near = np.abs(p[1:] - wnl["C_star"]) < 0.1
    assert ds[near].min() < 0.5 * ds.max()


def test_imperfect_amplitude_matches_cubic(connected, wnl):
    """Near onset the connected branch follows c3 a^3 - c2 (C - C*) a + kappa0 = 0."""
    b = connected
    C, th = b.column("C"), b.column("theta0")
    sel = np.abs(C - wnl["C_star"]) < 0.03 * wnl["C_star"]
    assert sel.sum() >= 3
    for Ci, ti in zip(C[sel], th[sel], strict=True):
        roots = amplitude_roots(wnl, Ci, kappa0=KAPPA)
        a = roots[0]  # the most negative root: the connected branch
        assert ti == pytest.approx(a, rel=0.08)


def test_perfect_pitchfork_amplitude(imperfect, connected, wnl):
    """Perfect beam (kappa0 -> 0 from a point of the imperfect branch, then Newton):
    |theta(0)| -> (c2 (C - C*) / c3)^(1/2) with a relative error that vanishes like C - C*."""
    sysm = imperfect
    Cs_fe = linear_buckling(DELTA, elements=32).C_star
    assert Cs_fe == pytest.approx(wnl["C_star"], rel=1e-6)
    b = connected
    i0 = int(np.argmin(np.abs(b.column("C") - 1.02 * wnl["C_star"])))
    q = b.points[i0].q
    sysm.disc.coeffs.kappa0.value = 0.0
    try:
        errs, dCs = [], []
        for f in (0.04, 0.02, 0.01, 0.005):
            C = wnl["C_star"] * (1 + f)
            q, _ = sysm.newton(q, C, 0.0)
            a = sysm.theta_at(q, 0.0)
            pred = np.sqrt(wnl["c2"] * (C - wnl["C_star"]) / wnl["c3"])
            errs.append(abs(abs(a) - pred) / pred)
            dCs.append(C - wnl["C_star"])
            assert stability(sysm, q, C, 0.0).stable
        slope = np.polyfit(np.log(dCs), np.log(errs), 1)[0]
        assert errs[-1] < 0.01
        assert 0.7 < slope < 1.3, (errs, slope)
    finally:
        sysm.disc.coeffs.kappa0.value = KAPPA


def test_disconnected_branch_fold(imperfect, connected, wnl):
    """The disconnected branch (unstable near-straight part -> fold -> stable buckled part towards
    +theta) is followed through its fold by pseudo-arclength; the fold sits where the cubic
    predicts: C_fold - C* = 3 c3 (kappa0 / (2 c3))^(2/3) / c2."""
    path = LoadPath("C")
    C0 = 8.5
    i0 = int(np.argmin(np.abs(connected.column("C") - C0)))
    q, _ = imperfect.newton(connected.points[i0].q, C0, 0.0)  # connected, theta(0) < 0
    assert imperfect.theta_at(q, 0.0) < -0.5
    d = imperfect.disc
    qm = q.copy()
    qm[d.idx_Y] *= -1
    qm[d.idx_t] *= -1
    qm[d.idx_N[1::2]] *= -1  # mirror: a guess for the other stable branch
    b = trace(imperfect, path, qm, C0, 7.5, ds=0.02, ds_max=0.05, p_scale=1.0)
    assert b.points[0].theta0 > 0.5 and b.points[0].stable
    assert len(b.folds) == 1 and not b.bifurcations
    fold = b.folds[0]
    pred = wnl["C_star"] + 3 * wnl["c3"] * (KAPPA / (2 * wnl["c3"])) ** (2 / 3) / wnl["c2"]
    assert (fold.p - wnl["C_star"]) == pytest.approx(pred - wnl["C_star"], rel=0.02)
    # stability: stable on the buckled side, unstable on the near-straight side of the fold
    i = fold.index
    st = [pt.stable for pt in b.points]
    assert all(st[: i - 1]) and not any(st[i + 1 :])
    assert b.points[-1].p == pytest.approx(C0)  # back at C0 on the unstable part


@pytest.fixture(scope="module")
def arch():
    z = lambda T: 0.0  # noqa: E731
    pr = RodProblem(
        support="arch",
        delta=0.138,
        damping_number=0.0,
        centrifugal_number=z,
        euler_number=z,
        omega_tstar=z,
        duration=1.0,
        end_shortening=0.05,
        inertia=False,
        damping=False,
        coriolis=False,
    )
    return StaticSystem(pr, 32)


def test_arch_snap_fold(arch):
    """Arch under increasing E: stable up to a fold (snap-through), unstable after it."""
    path = LoadPath("E", C0=0.0)
    q = equilibrium(arch, path, 0.0)
    assert arch.midpoint_deflection(q) > 0.1
    b = trace(arch, path, q, 0.0, 200.0, ds=0.01, ds_max=0.05, max_points=100)
    assert len(b.folds) >= 1
    f = b.folds[0]
    st = [pt.stable for pt in b.points]
    assert all(st[: f.index - 1]) and not st[f.index + 1]
    assert 10.0 < f.p < 200.0
    E = b.column("p")
    assert E[: f.index].max() <= f.p + 1e-6 * f.p  # the fold is the maximum of E
    # refined fold: the smallest finite eigenvalue vanishes there (static = dynamic criterion)
    assert f.refined
    lam = stability(arch, f.q, 0.0, f.p).eigenvalues
    assert abs(lam[0].real) < 1e-6 * abs(lam[1].real)
    assert abs(b.points[f.index - 1].lam_min) > 100 * abs(lam[0].real)
    # natural-parameter continuation cannot pass the fold: it stops short of it
    bn = trace(
        arch,
        path,
        q,
        0.0,
        200.0,
        method="natural",
        ds=5.0,
        ds_max=20.0,
        ds_min=1e-3,
        with_stability=False,
    )
    assert bn.points[-1].p < f.p + 1e-6 * f.p
    assert bn.points[-1].p > 0.9 * f.p
    assert "ds_min" in bn.stop_reason


def test_bifurcation_of_perfect_beam_and_switching(wnl):
    """Perfect cantilever: the straight branch's bifurcation (lambda_min sign change, refined) is
    the FE buckling eigenvalue; switching gives the two mirror-symmetric stable buckled branches
    whose amplitude follows (c2 (C - C*)/c3)^(1/2) near onset."""
    from fem.continuation import locate_bifurcation, switch_branch

    sysm = StaticSystem(straight_cantilever(DELTA), 32)
    path = LoadPath("C")
    q = equilibrium(sysm, path, 0.0)
    b = trace(sysm, path, q, 0.0, 9.0, ds=0.05, ds_max=0.1, keep_states=True)
    assert len(b.bifurcations) == 1 and not b.folds
    pb, qb = locate_bifurcation(sysm, path, b, b.bifurcations[0])
    Cs_fe = linear_buckling(DELTA, system=sysm).C_star
    assert pb == pytest.approx(Cs_fe, rel=1e-9)
    ups = [switch_branch(sysm, path, qb, pb, 9.0, sign=s, ds=0.02, ds_max=0.1) for s in (1, -1)]
    for up in ups:
        assert up.points[-1].p == pytest.approx(9.0)
        assert all(pt.stable for pt in up.points)
    th_plus, th_minus = ups[0].points[-1].theta0, ups[1].points[-1].theta0
    assert th_plus == pytest.approx(-th_minus, rel=1e-8)
    # amplitude near onset along the switched branch
    up = ups[0]
    C, th = up.column("C"), np.abs(up.column("theta0"))
    sel = (C - wnl["C_star"] > 0) & (C - wnl["C_star"] < 0.01 * wnl["C_star"])
    assert sel.any()
    pred = np.sqrt(wnl["c2"] * (C[sel] - wnl["C_star"]) / wnl["c3"])
    assert np.all(np.abs(th[sel] / pred - 1.0) < 0.02)


def test_branch_cli(tmp_path):
    import csv

    from runs.cli import main

    out = tmp_path / "br"
    rc = main(
        [
            "branch",
            "cantilever_straight",
            "--param",
            "Omega",
            "--to",
            "12",
            "--alpha",
            "0",
            "--elements",
            "16",
            "--switch",
            "--out",
            str(out),
            "--quiet",
        ]
    )
    assert rc == 0
    rows = list(csv.DictReader(open(out / "branch.csv")))
    labels = {r["branch"] for r in rows}
    assert labels == {"main", "bifurcated+", "bifurcated-"}
    ev = list(csv.DictReader(open(out / "events.csv")))
    assert len(ev) == 1 and ev[0]["kind"] == "bifurcation"
    # Omega_c = (C*/k)^(1/2) with k = C / Omega^2 of the scene
    from runs.scene import load_scene, resolve_scene_path

    sc = load_scene(resolve_scene_path("cantilever_straight"))
    k = sc.groups().centrifugal_per_omega2
    Cs = weakly_nonlinear_constants(sc.groups().delta)["C_star"]
    assert float(ev[0]["p"]) == pytest.approx((Cs / k) ** 0.5, rel=1e-5)
    assert (out / "branch.png").exists() and (out / "branch.pdf").exists()
    main_rows = [r for r in rows if r["branch"] == "main"]
    stab = [(float(r["p"]), r["stable"]) for r in main_rows]
    assert all(s == "1" for p, s in stab if p < 0.99 * float(ev[0]["p"]))
    assert all(s == "0" for p, s in stab if p > 1.01 * float(ev[0]["p"]))


def test_arch_fold_mesh_convergence(arch):
    """The refined fold E converges under refinement (16, 32, 64 elements: ratio ~ 2^4)."""
    path = LoadPath("E", C0=0.0)
    folds = []
    for n in (16, 32, 64):
        sysm = arch if n == 32 else StaticSystem(arch.problem, n)
        q = equilibrium(sysm, path, 0.0)
        b = trace(
            sysm, path, q, 0.0, 200.0, ds=0.01, ds_max=0.05, max_points=40, with_stability=False
        )
        assert b.folds and b.folds[0].refined
        folds.append(b.folds[0].p)
    d1, d2 = abs(folds[0] - folds[1]), abs(folds[1] - folds[2])
    assert d2 < d1 / 8
    assert d2 / folds[2] < 2e-5


def test_branch_cli_mirror_curved(tmp_path):
    """Naturally curved cantilever under the Omega ramp: the main branch is smooth and stable,
    the disconnected branch (mirror) has one fold, stable beyond it, unstable before."""
    import csv

    from runs.cli import main

    out = tmp_path / "br"
    rc = main(
        [
            "branch",
            "cantilever_curved_plus",
            "--param",
            "Omega",
            "--to",
            "15",
            "--elements",
            "16",
            "--mirror",
            "--out",
            str(out),
            "--quiet",
        ]
    )
    assert rc == 0
    rows = list(csv.DictReader(open(out / "branch.csv")))
    main_rows = [r for r in rows if r["branch"] == "main"]
    disc = [r for r in rows if r["branch"] == "disconnected"]
    assert all(r["stable"] == "1" for r in main_rows)
    ev = list(csv.DictReader(open(out / "events.csv")))
    assert [(e["branch"], e["kind"]) for e in ev] == [("disconnected", "fold")]
    ym_main, ym_disc = float(main_rows[-1]["Ym"]), float(disc[0]["Ym"])
    assert np.sign(ym_main) != np.sign(ym_disc)
    assert disc[0]["stable"] == "1" and disc[-1]["stable"] == "0"
    assert float(disc[-1]["p"]) == pytest.approx(15.0)


def test_fe_buckling_table_wrapper():
    from runs.equilibrium.branch import fe_buckling_table

    rows = fe_buckling_table([0.0], elements=8)
    assert rows[0]["C_star_rel_error"] < 1e-3
