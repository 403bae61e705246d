"""The version a user sees (``gyrorod --version``, ``runs.__version__``) is the package's."""

import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

import runs

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT_VERSION = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]


def test_package_version_is_pyproject_version():
    assert runs.__version__ == PYPROJECT_VERSION


def test_cli_version_prints_name_and_version():
    out = subprocess.run(
        [sys.executable, "-m", "runs.cli", "--version"], capture_output=True, text=True, check=True
    )
    assert out.stdout.strip() == f"gyrorod {PYPROJECT_VERSION}"


def test_public_api_names_resolve():
    for name in runs.__all__:
        assert getattr(runs, name) is not None, name
    assert set(runs.__all__) <= set(dir(runs))


def test_unknown_attribute_is_an_attribute_error():
    with pytest.raises(AttributeError, match="no_such_name"):
        runs.no_such_name  # noqa: B018
