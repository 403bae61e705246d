"""PETSc started by fem.petsc_init: no options file, no PETSC_OPTIONS, only what gyrorod sets.

Each case is a fresh Python process (PETSc starts once per process) in a folder holding every
options source PETSc reads at start-up, each setting a monitor that writes its own file.
"""

from __future__ import annotations

import pytest
import support_probe as sp

PETSC_SCRIPT = """
import sys
mode, monitor = sys.argv[1], sys.argv[2]
if mode == "start":
    from fem.petsc_init import PETSc
else:
    import dolfinx_solver  # noqa: F401
    from petsc4py import PETSc
opts = PETSc.Options()
# a SNES under the solver's prefix, as fem.discretization.configure_snes makes it
A = PETSc.Mat().createAIJ([2, 2], nnz=1, comm=PETSc.COMM_SELF)
A.setValue(0, 0, 2.0); A.setValue(1, 1, 3.0); A.assemble()
b, x, r = A.createVecLeft(), A.createVecRight(), A.createVecLeft()
b.set(1.0)
def F(s, x, f):
    A.mult(x, f); f.axpy(-1.0, b)
snes = PETSc.SNES().create(PETSc.COMM_SELF)
snes.setOptionsPrefix("rod_")
snes.setFunction(F, r); snes.setJacobian(lambda *a: None, A, A)
snes.setFromOptions(); snes.solve(None, x)
print(sorted(opts.getAll()))
"""


@pytest.fixture(scope="module")
def petsc_sources(tmp_path_factory):
    """A folder holding every options source PETSc reads, each setting a monitor to a file."""
    d = tmp_path_factory.mktemp("petscrc")
    (d / "home").mkdir()
    files = {name: d / f"{name}.txt" for name in ("dot", "plain", "home", "env")}
    (d / ".petscrc").write_text(f"-rod_snes_monitor ascii:{files['dot']}\n-from_dot 1\n")
    (d / "petscrc").write_text(f"-rod_ksp_monitor ascii:{files['plain']}\n-from_plain 1\n")
    (d / "home" / ".petscrc").write_text(
        f"-rod_snes_converged_reason ascii:{files['home']}\n-from_home 1\n"
    )
    env = sp.environment(
        d / "home",
        PETSC_OPTIONS=f"-rod_ksp_converged_reason ascii:{files['env']} -from_env 1",
    )
    return d, files, env


def test_a_bare_petsc_import_reads_every_source(petsc_sources):
    """The control: today's ``from petsc4py import PETSc`` reads all four."""
    d, files, env = petsc_sources
    for f in files.values():
        f.unlink(missing_ok=True)
    o = sp.python(PETSC_SCRIPT, "bare", "-", cwd=d, env=env, timeout=60)
    assert o.rc == 0, str(o)
    for name in ("from_dot", "from_plain", "from_home", "from_env"):
        assert name in o.out, o.out
    assert all(f.exists() for f in files.values()), {k: f.exists() for k, f in files.items()}


def test_fem_petsc_init_reads_none_of_them(petsc_sources):
    d, files, env = petsc_sources
    for f in files.values():
        f.unlink(missing_ok=True)
    o = sp.python(PETSC_SCRIPT, "start", "-", cwd=d, env=env, timeout=60)
    assert o.rc == 0, str(o)
    assert o.out.strip() == "['skip_petscrc']", o.out
    assert not any(f.exists() for f in files.values()), {k: f.exists() for k, f in files.items()}


def test_fem_petsc_init_refuses_to_pretend_after_a_bare_import(tmp_path):
    o = sp.python(
        """
        import dolfinx_solver
        from petsc4py import PETSc
        try:
            import fem.petsc_init
        except RuntimeError as exc:
            print("refused:", type(exc).__name__, exc)
        """,
        cwd=tmp_path,
        timeout=60,
    )
    assert o.rc == 0 and "refused: PETScStartError" in o.out, str(o)


def test_the_options_gyrorod_sets_still_reach_petsc(tmp_path):
    """What gyrorod sets itself (configure_snes) still reaches PETSc."""
    o = sp.python(
        """
        from fem.petsc_init import PETSc
        opts = PETSc.Options()
        opts["rod_snes_rtol"] = "1e-9"
        snes = PETSc.SNES().create(PETSc.COMM_SELF)
        snes.setOptionsPrefix("rod_")
        snes.setFromOptions()
        print(snes.getTolerances()[0])
        """,
        cwd=tmp_path,
        timeout=60,
    )
    assert o.rc == 0 and float(o.out.split()[-1]) == 1e-9, str(o)
