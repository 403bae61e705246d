"""The error every bad input ends in: one line naming the field, the value and what is allowed.

Defined here, below every other ``runs`` module, so that modules ``runs.scene`` itself uses
(``runs.scene.petsc_options``) can raise it too; ``runs.scene.SceneError`` is the same class.
"""


class SceneError(ValueError):
    """A scene value is missing, misspelled, of the wrong type or out of range."""
