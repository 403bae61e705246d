"""The import graph: no cycles, arrows one way (read from the source, function-local imports too).

Layers, bottom up: ``forms`` (UFL only) < ``fem`` < ``runs`` (the library); ``postprocess``
needs neither DOLFINx nor ``runs``; the studies (``runs.studies``) and the figure scripts
(``runs.figures``) sit on top, and no library module imports them. Inside ``runs`` the
subsystems are layered too (:data:`RUNS_LAYERS`): the scene model, the equilibrium analyses,
one run, then sweeps and verification (which run scenes), then the command line. Imports inside
functions count: the two cycles this replaced were hidden in them.

A package's ``__init__`` may import its own modules (its public names); a module inside the
package importing a sibling does not count as importing the package again (Python has already
started it), but importing the package's ``__init__`` explicitly does: that would be a cycle.
"""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("fem", "forms", "postprocess", "runs")
DOLFINX_STACK = ("dolfinx", "dolfinx_solver", "petsc4py", "slepc4py", "ufl", "basix", "mpi4py")


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def imports_of(path: Path, modules: set[str], top_only: bool = False) -> set[str]:
    """The modules this file imports: project modules and external roots.

    Anywhere in the file, or with ``top_only`` only at import time (module level, including
    module-level if/try blocks, not inside functions or classes).
    """
    tree = ast.parse(path.read_text())
    if top_only:
        nodes, todo = [], list(tree.body)
        while todo:
            n = todo.pop()
            nodes.append(n)
            if isinstance(n, (ast.If, ast.Try)):
                todo.extend(ast.iter_child_nodes(n))
    else:
        nodes = ast.walk(tree)
    out = set()
    for node in nodes:
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            # "from pkg import mod" imports pkg.mod when that is a module
            names = [
                f"{node.module}.{a.name}" if f"{node.module}.{a.name}" in modules else node.module
                for a in node.names
            ]
        else:
            continue
        for n in names:
            out.add(n if n.split(".")[0] in PACKAGES else n.split(".")[0])
    return out


def _graph(top_only: bool) -> dict[str, set[str]]:
    files = [p for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py")]
    modules = {module_name(p) for p in files}
    g = {module_name(p): imports_of(p, modules, top_only) for p in files}
    for m, deps in g.items():  # importing a.b.c imports a and a.b first
        for d in list(deps):
            parts = d.split(".")
            deps.update(
                p
                for p in (".".join(parts[:i]) for i in range(1, len(parts)))
                if p in g and not m.startswith(p + ".")  # (m's own packages: already started)
            )
        deps.discard(m)
    return g


@pytest.fixture(scope="module")
def graph() -> dict[str, set[str]]:
    """Module -> every module it imports, function-local imports included."""
    return _graph(top_only=False)


@pytest.fixture(scope="module")
def import_time_graph() -> dict[str, set[str]]:
    """Module -> the modules importing it imports (module level only)."""
    return _graph(top_only=True)


def test_no_import_cycles(graph):
    project = {m: {d for d in deps if d in graph} for m, deps in graph.items()}
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m):
        state[m] = 1
        stack.append(m)
        for d in sorted(project[m]):
            if state.get(d) == 1:
                cycle = stack[stack.index(d) :] + [d]
                pytest.fail("import cycle: " + " -> ".join(cycle))
            if d not in state:
                visit(d)
        stack.pop()
        state[m] = 2

    for m in sorted(project):
        if m not in state:
            visit(m)


def _deps(graph, prefix):
    return {
        (m, d)
        for m, deps in graph.items()
        if m == prefix or m.startswith(prefix + ".")
        for d in deps
    }


def test_forms_depend_on_ufl_only(graph):
    bad = {
        (m, d)
        for m, d in _deps(graph, "forms")
        if d.split(".")[0] in PACKAGES and not d.startswith("forms")
    }
    assert not bad, bad


def test_fem_never_imports_runs_or_postprocess(graph):
    bad = {(m, d) for m, d in _deps(graph, "fem") if d.split(".")[0] in ("runs", "postprocess")}
    assert not bad, bad


def test_postprocess_needs_neither_dolfinx_nor_runs(graph):
    bad = {
        (m, d)
        for m, d in _deps(graph, "postprocess")
        if d.split(".")[0] in ("runs", "fem", "forms", *DOLFINX_STACK)
    }
    assert not bad, bad


RUNS_LAYERS = (
    ("runs", "runs.errors"),
    ("runs.scene",),
    ("runs.equilibrium",),
    ("runs.run",),
    ("runs.sweep", "runs.verification"),
    ("runs.cli",),
    ("runs.studies", "runs.figures"),
)
"""The subsystems of ``runs``, bottom up; a module imports its own subsystem or lower ones."""


def _subsystem(module: str) -> tuple[int, str] | None:
    """(layer, subsystem) of a ``runs`` module (the longest subsystem name it starts with)."""
    found = [
        (len(name), i, name)
        for i, names in enumerate(RUNS_LAYERS)
        for name in names
        if module == name or module.startswith(name + ".")
    ]
    return max(found)[1:] if found else None


def test_every_runs_module_belongs_to_a_subsystem(graph):
    assert not [m for m in graph if m.startswith("runs.") and _subsystem(m) is None]


def test_runs_subsystems_import_only_their_own_or_lower_ones(graph):
    bad = set()
    for m, d in _deps(graph, "runs"):
        if d.split(".")[0] != "runs" or d == "runs":
            continue
        (lm, sm), (ld, sd) = _subsystem(m), _subsystem(d)
        if ld > lm or (ld == lm and sd != sm and sm not in ("runs.studies", "runs.figures")):
            bad.add((m, d))
    assert not bad, sorted(bad)


def test_the_library_never_imports_studies_or_figures(graph):
    scripts = ("runs.studies", "runs.figures")
    bad = {
        (m, d)
        for m, d in _deps(graph, "runs")
        if not m.startswith(scripts) and d.startswith(scripts)
    }
    assert not bad, bad


@pytest.mark.parametrize(
    "module",
    [
        "fem",
        "fem.problem",
        "fem.profile",
        "fem.mol",
        "fem.weakly_nonlinear",
        "fem.references",
        "postprocess.io",
        "postprocess.metrics",
        "runs.scene",
        "runs.run",
        "runs.run.runner",
        "runs.cli",
        "runs.sweep",
        "runs.verification.convergence",
        "runs.equilibrium.buckling",
    ],
)
def test_importing_the_mol_side_needs_no_dolfinx(import_time_graph, module):
    """The MoL reference, the scene model, the runner and the CLI import without DOLFINx, PETSc
    or UFL (the FE solver's modules import them when a run needs them)."""
    g = import_time_graph
    seen, todo = set(), [module]
    while todo:
        m = todo.pop()
        if m not in seen:
            seen.add(m)
            todo.extend(d for d in g.get(m, ()) if d in g)
    heavy = {(m, d) for m in seen for d in g[m] if d in DOLFINX_STACK}
    assert not heavy, heavy


PETSC_STARTERS = ("dolfinx", "petsc4py", "slepc4py")
"""Importing any of these starts PETSc (DOLFINx and SLEPc import petsc4py.PETSc)."""


def _scopes(tree: ast.AST):
    """The module and every function of a parsed file, each with its own statements."""
    yield tree
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            yield node


def _own_imports(scope) -> list[tuple[int, str]]:
    """(line, module) of the imports directly in ``scope`` (not in nested functions)."""
    out, todo = [], list(ast.iter_child_nodes(scope))
    while todo:
        n = todo.pop()
        if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef, ast.Lambda)):
            continue
        if isinstance(n, ast.Import):
            out += [(n.lineno, a.name) for a in n.names]
        elif isinstance(n, ast.ImportFrom) and n.module and not n.level:
            out.append((n.lineno, n.module))
        todo.extend(ast.iter_child_nodes(n))
    return sorted(out)


def _petsc_started_elsewhere(path: Path) -> list[str]:
    """Imports of dolfinx/petsc4py/slepc4py not preceded by ``fem.petsc_init`` in their scope.

    The module's own imports run before any of its functions, so an import of
    ``fem.petsc_init`` at module level covers the functions too.
    """
    tree = ast.parse(path.read_text())
    module_level = _own_imports(tree)
    covered_everywhere = any(m == "fem.petsc_init" for _, m in module_level)
    bad = []
    for scope in _scopes(tree):
        started = covered_everywhere and scope is not tree
        for line, m in _own_imports(scope):
            if m == "fem.petsc_init":
                started = True
            elif m.split(".")[0] in PETSC_STARTERS and not started:
                bad.append(f"{path.relative_to(ROOT)}:{line} imports {m}")
    return bad


def test_petsc_is_started_only_by_fem_petsc_init():
    """PETSc reads no options file or PETSC_OPTIONS: every import that starts it comes after
    ``fem.petsc_init`` (``-skip_petscrc``), in the library and in the tests alike."""
    files = [p for d in (*PACKAGES, "tests") for p in (ROOT / d).rglob("*.py")]
    bad = [b for p in files if p.name != "petsc_init.py" for b in _petsc_started_elsewhere(p)]
    assert not bad, bad
