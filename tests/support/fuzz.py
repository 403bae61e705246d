"""Fuzzed scenes and scene files (hypothesis, derandomized): a Scene or one clean SceneError."""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

from tests.support.processes import ROOT
from tests.support.tally import Tally, clean_refusal


def scene_trees():
    """A hypothesis strategy of scene-like nested tables: real sections and keys, plus noise."""
    from hypothesis import strategies as st

    from runs.scene import SECTIONS

    numbers = st.one_of(
        st.floats(allow_nan=True, allow_infinity=True),
        st.sampled_from([0.0, -0.0, 1e-308, 5e-324, 1e308, -1e308, 1e6, 1e-6, 2.0, 0.5, -1.0]),
        st.integers(min_value=-(2**63), max_value=2**63 - 1),
        st.sampled_from([0, 1, 2, 3, 16, 100, 2000, 8000, 8001, 10**9]),
    )
    scalars = st.one_of(
        numbers,
        st.booleans(),
        st.text(max_size=12),
        st.sampled_from(
            [
                "fe",
                "mol",
                "arch",
                "cantilever",
                "protocol",
                "constant",
                "samples",
                "python",
                "midpoint",
                "ascii:/tmp/x",
                "timeseries",
                "vtu",
            ]
        ),
    )
    values = st.recursive(
        scalars,
        lambda inner: st.one_of(
            st.lists(inner, max_size=4),
            st.dictionaries(
                st.sampled_from(["inner", "outer", "s", "values", "x"]) | st.text(max_size=6),
                inner,
                max_size=3,
            ),
        ),
        max_leaves=8,
    )
    keys = {
        name: [f.name for f in __import__("dataclasses").fields(cls)] + ["bogus"]
        for name, cls in SECTIONS.items()
    }
    petsc = st.dictionaries(
        st.sampled_from(
            [
                "snes_rtol",
                "pc_type",
                "pc_python_type",
                "snes_monitor",
                "options_file",
                "ksp_view",
                "snes_max_it",
                "mat_mumps_icntl_14",
                "bogus",
            ]
        ),
        scalars,
        max_size=3,
    )

    def section(name):
        ks = st.sampled_from(keys[name])
        tab = st.dictionaries(ks, values, max_size=4)
        if name == "solver":
            tab = st.one_of(tab, st.fixed_dictionaries({}, optional={"petsc": petsc}))
        return tab

    sections = st.fixed_dictionaries({}, optional={n: section(n) for n in SECTIONS})
    # a valid scene with one to three keys changed: reaches the checks behind the first key
    # (consistency, dimensionless groups, run size) that random trees rarely get past
    from runs.scene import Scene

    base = Scene().to_dict()
    paths = [(sec, k) for sec, tab in base.items() for k in tab]
    extremes = st.one_of(
        numbers,
        st.floats(min_value=-1e3, max_value=1e3),
        scalars,
        st.floats(min_value=1e-9, max_value=1e9),
    )

    def perturb(changes):
        tree = {sec: dict(tab) for sec, tab in base.items()}
        for (sec, k), v in changes:
            tree[sec][k] = v
        return tree

    perturbed = st.lists(st.tuples(st.sampled_from(paths), extremes), min_size=1, max_size=3).map(
        perturb
    )
    return st.one_of(
        perturbed,
        perturbed,
        sections,
        st.dictionaries(st.text(max_size=8), values, max_size=3),
        values,
    )


def fuzz_scenes(tally: Tally, examples: int) -> None:
    """Random scene trees through ``scene_from_dict``: a Scene or one clean SceneError."""
    from hypothesis import HealthCheck, given, settings

    from runs.scene import Scene, scene_from_dict

    @settings(
        max_examples=examples,
        derandomize=True,
        database=None,
        deadline=None,
        suppress_health_check=list(HealthCheck),
    )
    @given(scene_trees())
    def case(tree):
        try:
            sc = scene_from_dict(tree)
            tally.add("handled" if isinstance(sc, Scene) else "traceback", repr(tree)[:200])
        except Exception as exc:  # noqa: BLE001 - counted
            tally.add(
                "handled" if clean_refusal(exc) else "traceback",
                f"{type(exc).__name__}: {exc} <- {repr(tree)[:200]}",
            )

    case()


def fuzz_scene_files(tally: Tally, examples: int) -> None:
    """Random bytes and texts as scene files, and random ``--set`` strings."""
    from hypothesis import HealthCheck, given, settings
    from hypothesis import strategies as st

    from runs.scene import apply_overrides, load_scene, read_scene_data, scene_from_dict

    base = (ROOT / "runs" / "scenes" / "cantilever_straight.toml").read_bytes()
    tmp = Path(tempfile.mkdtemp(prefix="gyrorod-fuzz-"))
    contents = st.one_of(
        st.binary(max_size=300),
        st.text(max_size=300).map(lambda t: t.encode("utf-8", "surrogatepass")),
        st.sampled_from(
            [
                b"\xef\xbb\xbf" + base,
                base.replace(b"\n", b"\r\n"),
                b"\x00" * 10,
                base[:57],
                b"[material\n",
                b"a = " + b"[" * 2000 + b"]" * 2000,
                b"\xff\xfe" + base,
                base + b"\n[material]\n",
            ]
        ),
        st.binary(max_size=40).map(lambda b: base[:200] + b + base[200:]),
    )
    sets = st.lists(
        st.one_of(
            st.text(max_size=30),
            st.sampled_from(
                [
                    "geometry.length=1e308",
                    "a.b=c",
                    "=",
                    "x",
                    "loading.omega_e=[[[",
                    "solver.petsc.pc_type='python'",
                    "geometry.thickness={inner=1,outer=2}",
                    "output.fields=[]",
                    "material=3",
                    "material.youngs_modulus.x=1",
                ]
            ),
        ),
        max_size=3,
    )

    @settings(
        max_examples=examples,
        derandomize=True,
        database=None,
        deadline=None,
        suppress_health_check=list(HealthCheck),
    )
    @given(contents, sets)
    def case(data, overrides):
        path = tmp / "scene.toml"
        path.write_bytes(data)
        try:
            raw, _ = read_scene_data(path)
            scene_from_dict(apply_overrides(raw, overrides))
            tally.add("handled")
        except Exception as exc:  # noqa: BLE001 - counted
            tally.add(
                "handled" if clean_refusal(exc) else "traceback",
                f"{type(exc).__name__}: {exc} <- {data[:80]!r} {overrides!r}",
            )

    try:
        case()
        # a 50 MB file: refused by its size without reading it all
        big = tmp / "big.toml"
        with open(big, "wb") as f:
            f.truncate(50 * 2**20)
        try:
            load_scene(big)
            tally.add("traceback", "a 50 MB scene file was accepted")
        except Exception as exc:  # noqa: BLE001 - counted
            tally.add("handled" if clean_refusal(exc) else "traceback", str(exc))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
