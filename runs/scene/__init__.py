"""Scene model: a simulation described in SI units, read from TOML into typed dataclasses.

A scene file has the sections ``[material]``, ``[geometry]``, ``[support]``, ``[loading]``,
``[physics]``, ``[discretization]``, ``[output]`` and ``[solver]`` (with ``[solver.petsc]``).
Every key has a unit, a default and an allowed range, declared once with the field
(``runs.scene.sections``, by ``runs.scene.keys.key``); the key table is generated from the same
declarations (``gyrorod keys``). Validation (``runs.scene.validate``) runs before any solve and
raises :class:`SceneError` naming the field, the value and the allowed range.

The modules: ``keys`` (how a key is declared), ``sections`` (the keys), ``model`` (the
:class:`Scene`, its dimensionless groups and the problem the solvers get), ``loading`` and
``tabulated`` (Omega(t) programs), ``validate``, ``files`` (reading files, ``--set``
overrides), ``limits`` (what a run may cost), ``choice`` (the first choice of keys left to the
accuracy target) and ``petsc_options`` (what PETSc options a scene file may set).
"""

from runs.errors import SceneError
from runs.scene.files import (
    MAX_SCENE_BYTES,
    SCENES_DIR,
    apply_overrides,
    load_scene,
    parse_override,
    parse_value,
    read_scene_data,
    resolve_scene_path,
    shipped_scenes,
)
from runs.scene.keys import AUTO, KeySpec
from runs.scene.model import DimensionlessGroups, Scene
from runs.scene.sections import (
    SECTIONS,
    Discretization,
    Geometry,
    Loading,
    Material,
    Output,
    PhysicsSection,
    Solver,
    Support,
    key_table,
)
from runs.scene.validate import check_solver_limits, scene_from_dict

__all__ = [
    "AUTO",
    "MAX_SCENE_BYTES",
    "SCENES_DIR",
    "SECTIONS",
    "DimensionlessGroups",
    "Discretization",
    "Geometry",
    "KeySpec",
    "Loading",
    "Material",
    "Output",
    "PhysicsSection",
    "Scene",
    "SceneError",
    "Solver",
    "Support",
    "apply_overrides",
    "check_solver_limits",
    "key_table",
    "load_scene",
    "parse_override",
    "parse_value",
    "read_scene_data",
    "resolve_scene_path",
    "scene_from_dict",
    "shipped_scenes",
]
