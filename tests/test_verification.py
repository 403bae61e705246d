"""The FE solver against the MoL reference on the paper's scenes (stored reference data).

The reference files in tests/data/reference were computed by the repo's MoL solver with
``python -m runs.verification.reference`` (rerun it after changing the MoL solver or the
scenes; the slow test below checks that a stored file is still what the command produces);
``python -m runs.verification.reference --compare`` prints the table these tests assert on. The
FE solver must agree: Ym(t) within 1e-3 (units of L) over the whole run, the same buckling
direction, onset C_c within 1 %, and for the arches the same snapping outcome, the same snap
time and the same pre-snap curve.
"""

import numpy as np
import pytest

from runs.verification.reference import (
    ARCH_RUN_CASES,
    CASES,
    POST_MEAN_TOLERANCE,
    compare,
    compare_run,
    read_reference,
    source_data_dir,
    write_reference,
)

CANTILEVERS = [n for n in CASES if CASES[n][0] != "arch"]
ARCHES = [n for n in CASES if CASES[n][0] == "arch" and n not in ARCH_RUN_CASES]


@pytest.mark.parametrize("name", CANTILEVERS)
def test_cantilever_matches_mol_reference(name, reference_dir):
    r = compare(name, reference_dir)
    assert r["max_abs_dYm"] < 1e-3
    assert r["C_c_mol"] is not None, "every verification cantilever buckles"
    assert r["direction_fe"] == r["direction_mol"]
    assert r["C_c_fe"] == pytest.approx(r["C_c_mol"], rel=0.01)


@pytest.mark.parametrize("name", ARCHES)
def test_arch_matches_mol_reference(name, reference_dir):
    r = compare(name, reference_dir)
    assert r["snapped_fe"] == r["snapped_mol"]
    assert (r["t_snap_fe"] is None) == (r["t_snap_mol"] is None)
    assert r["max_abs_dYm"] < 1e-3
    if r["t_snap_mol"] is not None:
        assert r["t_snap_fe"] == pytest.approx(r["t_snap_mol"], abs=0.011)


# The arch through the whole run (snap, arrest, final hold) at the arch scene's own settings. The
# no-snap cases are cheap (~7 s); every snapping case costs 2-3 minutes (adaptive steps through
# the arrest plus the outcome check's companion), so they run with -m slow.
CHEAP_RUNS = ("archA_alpha11", "archB_alpha19")
# archB_alpha137 (5.4x): both solvers snap at 2.1018 s and the arch rings across the chord; the
# final hold's mean sits at the edge of a well (the band is half the rest deflection, 0.082).
# The run at the scene's settings ends just inside the inverted well (-0.0825); its outcome
# levels resolve it at level 2 in neither well (-0.0765), the stored MoL's (N = 100) reading
# too, but on the other side of the chord (+0.071): the outcomes agree, the means differ by
# 0.15, and a 0.6 s mean is no converged statistic there. The MoL at N = 200 was not computed.
UNSETTLED = {
    "archB_alpha137": "final-hold mean FE -0.0765 (neither well, level 2) vs MoL "
    "+0.071 (neither well): outcomes agree, means do not"
}
RUNS = [
    n
    if n in CHEAP_RUNS
    else pytest.param(
        n,
        marks=[pytest.mark.slow]
        + ([pytest.mark.xfail(strict=True, reason=UNSETTLED[n])] if n in UNSETTLED else []),
    )
    for n in ARCH_RUN_CASES
]


@pytest.mark.parametrize("name", RUNS)
def test_arch_through_the_whole_run_matches_mol_reference(name, reference_dir):
    """The first passage and the snap time (to 2 ms) agree with the MoL, and the final well:
    the certified one where the reference is cut at its certificate, else the settled reading
    and the final hold's mean Ym (POST_MEAN_TOLERANCE); a well the FE certifies is the one it
    settles in."""
    if not (reference_dir / f"{name}.json").exists():
        pytest.skip(
            f"no stored MoL reference for {name} "
            f"(python -m runs.verification.reference --case {name})"
        )
    r = compare_run(name, reference_dir)
    assert r["first_passage_fe"] == r["first_passage_mol"], r
    if r["t_snap_mol"] is not None:
        assert r["t_snap_fe"] == pytest.approx(r["t_snap_mol"], abs=2e-3), r
    if r["certified_mol"] is not None:  # a reference cut at its energy certificate
        assert r["certified_fe"] == r["certified_mol"], r
        return
    assert r["snapped_fe"] == r["snapped_mol"], r
    assert abs(r["post_mean_fe"] - r["post_mean_mol"]) < POST_MEAN_TOLERANCE, r
    assert r["resolved_fe"] is not None
    if r["certified_fe"] is not None:  # the well certified in the hold is the one it ends in
        assert (r["certified_fe"] == -1) == r["snapped_fe"], r


def test_arch_run_references_cover_below_and_above_the_threshold(reference_dir):
    """Item 4 of the snap-through issue: two geometries, below and above the threshold."""
    metas = {
        n: read_reference(n, reference_dir)[1]["outcome"]
        for n in ARCH_RUN_CASES
        if (reference_dir / f"{n}.json").exists()
    }
    for geom in ("archA", "archB"):
        fp = [metas[n]["first_passage"] for n in metas if n.startswith(geom)]
        assert False in fp and fp.count(True) >= 2, (geom, fp)


def test_references_cover_the_required_cases(reference_dir):
    """Straight at alpha 1.5, 5, 10; curved +-1.5 1/m at low and high alpha; snap / no snap."""
    metas = {n: read_reference(n, reference_dir)[1] for n in [*CANTILEVERS, *ARCHES]}
    assert {metas[n]["direction"] for n in ("curved_plus_alpha2", "curved_plus_alpha10")} == {
        1,
        -1,
    }, "curvature wins at low alpha, the Euler force at high alpha"
    assert metas["arch_snap"]["snapped"] is True
    assert metas["arch_nosnap"]["snapped"] is False


def test_the_command_finds_the_stored_references_of_its_checkout(reference_dir):
    """``python -m runs.verification.reference`` and the studies read them from here."""
    assert source_data_dir() == reference_dir


@pytest.mark.slow
def test_stored_reference_is_what_the_command_produces(tmp_path, reference_dir):
    name = "straight_alpha10"
    write_reference(name, tmp_path)
    fresh, _ = read_reference(name, tmp_path)
    stored, _ = read_reference(name, reference_dir)
    assert np.max(np.abs(fresh["Ym"] - stored["Ym"])) < 1e-8


@pytest.mark.parametrize("name", [*CANTILEVERS, *ARCHES])
def test_stored_references_were_computed_at_the_commands_discretization(name, reference_dir):
    """A change of the reference's N or tolerances without regenerating the files fails here."""
    from runs.verification.reference import reference_discretization

    meta = read_reference(name, reference_dir)[1]
    assert meta["discretization"] == reference_discretization(name)


def test_arch_references_study_refuses_a_bad_specimen_before_any_run(tmp_path, capsys):
    from runs.studies.arch_references import main

    out = tmp_path / "refs"
    with pytest.raises(SystemExit) as e:
        main(["--specimen", "mine", "--set", "loading.alpha=-3", "--out", str(out)])
    assert e.value.code == 2
    assert "loading.alpha: -3" in capsys.readouterr().err
    assert not out.exists()


def test_arch_references_table_orders_levels_from_coarse_to_fine(tmp_path):
    """N = 60 sorts before N = 400 (not as text), and the finest level is the reference."""
    import json

    from runs.studies.arch_references import table

    t = np.linspace(0.0, 1.0, 11)
    for n, well, offset in ((400, -1, 0.0), (60, 1, 3e-4), (100, -1, 1e-4)):
        label = f"mol_N{n}_rtol1e-07"
        row = {"first_passage": True, "t_snap": 2.0, "certified_well": well}
        row |= {"after_hold": 0.1, "wall": 1.0}
        (tmp_path / f"mine_{label}.json").write_text(json.dumps(row))
        np.savez(tmp_path / f"mine_{label}.npz", t=t, Ym=0.1 + offset + 0 * t)
    text = table(tmp_path, ["mine"])
    rows = [line for line in text.splitlines() if line.startswith("| mine")]
    assert [r.split("|")[2].strip() for r in rows] == [
        "mol_N60_rtol1e-07",
        "mol_N100_rtol1e-07",
        "mol_N400_rtol1e-07",
    ]
    assert "3.0e-04" in rows[0] and "0.0e+00" in rows[2]
    assert text.endswith("the same: mol_N100_rtol1e-07, mol_N400_rtol1e-07")
