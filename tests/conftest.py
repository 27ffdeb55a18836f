import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


@pytest.fixture(scope="session")
def model():
    from ocp.model import load_model

    return load_model("myohand_r")


@pytest.fixture(scope="session")
def params(model):
    from ocp.parameters import load_muscle_parameters

    return load_muscle_parameters(model)


@pytest.fixture(scope="session")
def kinematics(model):
    from ocp.kinematics import ExactKinematics

    return ExactKinematics(model)


@pytest.fixture(autouse=True)
def _clean_cwd(tmp_path, monkeypatch):
    """Run every test in a scratch directory, so nothing lands in the checkout."""
    monkeypatch.chdir(tmp_path)
    yield
    assert not os.path.exists(tmp_path / "MUJOCO_LOG.TXT")
