"""The package as installed: its distribution name (PyPI's `empowered` is another project),
and, when `scripts/test.sh` built a wheel (EMPOWERED_WHEEL), that the wheel holds the
extension, the stub and `py.typed`, and that the tests import the installed wheel, not the
source folder."""

import importlib.metadata
import os
import zipfile
from pathlib import Path

import pytest

import empowered as em

REPO = Path(__file__).resolve().parents[2]


def test_the_distribution_is_empowered_skills():
    dist = importlib.metadata.distribution("empowered-skills")
    assert dist.version == em.__version__
    assert dist.metadata["Name"] == "empowered-skills"


@pytest.mark.skipif("EMPOWERED_WHEEL" not in os.environ, reason="needs the wheel scripts/test.sh builds")
def test_the_wheel_holds_the_stub_and_py_typed_and_is_what_is_imported():
    wheel = Path(os.environ["EMPOWERED_WHEEL"])
    assert wheel.name.startswith("empowered_skills-") and "abi3" in wheel.name
    names = set(zipfile.ZipFile(wheel).namelist())
    assert {"empowered/_core.pyi", "empowered/py.typed", "empowered/__init__.py"} <= names
    assert any(n.startswith("empowered/_core.") and n.endswith(".so") for n in names)
    installed = Path(em.__file__).resolve()
    assert REPO / "python" not in installed.parents, installed
    assert (installed.parent / "_core.pyi").exists() and (installed.parent / "py.typed").exists()
