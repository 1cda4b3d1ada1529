"""Shared set-up for the Python module's tests (run by ctest as Python.pytest, which sets
PYTHONPATH to the build's python/ folder and names the gbcam program and the test meshes)."""
import os
import pathlib

import numpy as np
import pytest

import gbcam


def _env_path(name):
    value = os.environ.get(name)
    if not value:
        pytest.fail(f"{name} is not set: run these tests through ctest (Python.pytest)")
    return pathlib.Path(value)


@pytest.fixture(scope="session")
def gbcam_bin():
    return _env_path("GBCAM_BIN")


@pytest.fixture(scope="session")
def stl_models():
    return _env_path("GBCAM_STL_MODELS_DIR")


@pytest.fixture(scope="session")
def source_dir():
    return _env_path("GBCAM_SOURCE")


def box_arrays(x1=40.0, y1=30.0, z1=10.0):
    """The box [0, x1] x [0, y1] x [0, z1] as vertex and triangle arrays (outward, counter-clockwise)."""
    v = np.array([[x1 if k & 1 else 0.0, y1 if k & 2 else 0.0, z1 if k & 4 else 0.0] for k in range(8)])
    t = np.array([[0, 2, 1], [1, 2, 3], [4, 5, 6], [5, 7, 6], [0, 1, 4], [1, 5, 4],
                  [2, 6, 3], [3, 6, 7], [0, 4, 2], [2, 4, 6], [1, 3, 5], [3, 7, 5]])
    return v, t


@pytest.fixture
def box_part():
    v, t = box_arrays()
    return gbcam.mesh_part(v, t, name="box")
