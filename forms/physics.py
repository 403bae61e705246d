"""The physics switches: which effects of the rotating frame enter the rod's equations.

The one definition of the switches (their names, what each switches, and the rule that a
quasi-static rod has no velocity terms). ``forms.rod`` reads them to leave a term out of the
forms, ``fem.problem.RodProblem`` carries them, and a scene's ``[physics]`` section has one key
per switch. Plain Python: importing it needs neither UFL nor DOLFINx.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Protocol


@dataclass(frozen=True)
class Switch:
    """One physics switch: its name and the effect it switches (units of the dimensional model).

    Attributes:
        name: the attribute of :class:`Physics` and the key of the scene's ``[physics]``.
        meaning: one line for users.
    """

    name: str
    meaning: str


SWITCHES = (
    Switch("centrifugal", "centrifugal force rhoA Omega^2 r"),
    Switch("euler", "Euler force -rhoA dOmega/dt e_z x r"),
    Switch("coriolis", "Coriolis force -2 rhoA Omega e_z x v"),
    Switch("damping", "viscous damping -eta v"),
    Switch("inertia", "inertia rhoA a (false: quasi-static, no Coriolis, no damping)"),
)
"""The switches, in the order of the scene's ``[physics]`` section."""

VELOCITY_TERMS = ("coriolis", "damping")
"""The switches of terms that act on the velocity: off whenever inertia is off."""


class HasSwitches(Protocol):
    """Anything that carries the five switches as boolean attributes (read-only will do)."""

    @property
    def centrifugal(self) -> bool: ...  # noqa: D102

    @property
    def euler(self) -> bool: ...  # noqa: D102

    @property
    def coriolis(self) -> bool: ...  # noqa: D102

    @property
    def damping(self) -> bool: ...  # noqa: D102

    @property
    def inertia(self) -> bool: ...  # noqa: D102


@dataclass(frozen=True, kw_only=True)
class Physics:
    """Which effects enter the equations; a term switched off is not assembled at all.

    The one place of the rule "no inertia, no damping and no Coriolis force": both act on the
    velocity, which a quasi-static problem does not have, so ``inertia=False`` switches them off
    whatever was asked (``Physics(inertia=False).damping`` is False).

    Attributes:
        centrifugal, euler, coriolis, damping, inertia: the switches (:data:`SWITCHES`).
    """

    centrifugal: bool = True
    euler: bool = True
    coriolis: bool = True
    damping: bool = True
    inertia: bool = True

    def __post_init__(self) -> None:
        if not self.inertia:
            for name in VELOCITY_TERMS:
                object.__setattr__(self, name, False)

    @staticmethod
    def of(switches: HasSwitches) -> Physics:
        """The switches of anything with the five attributes (a problem, a scene section)."""
        return Physics(**{s.name: bool(getattr(switches, s.name)) for s in SWITCHES})

    def as_dict(self) -> dict[str, bool]:
        """The switches by name."""
        return {f.name: getattr(self, f.name) for f in fields(Physics)}
