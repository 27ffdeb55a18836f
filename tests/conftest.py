import os
import sys
from pathlib import Path

# One OpenBLAS thread per test process, inherited by the xdist workers and by every
# subprocess a test starts: two test processes share the 2 cores of the CI machine, and
# OpenBLAS threads competing for busy cores spin (ocp/native/blas.py: the small polynomial
# fit of a fixture took 4-9 s with 2 threads per process, 0.65 s with 1).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import pytest  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


@pytest.fixture(scope="session", autouse=True)
def _one_blas_thread():
    """The same limit where numpy was imported before this file set the variable."""
    from ocp.native.blas import blas_threads

    with blas_threads(1):
        yield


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


@pytest.fixture(scope="session")
def small_polynomial_set(model, tmp_path_factory):
    """Exact-mode polynomials of power 3 on a coarse sampling (seconds), shared by tests."""
    from ocp.polynomials.cache import cached_polynomial_set
    from ocp.polynomials.sampling import SamplingConfig

    small = SamplingConfig(
        grid_points=4, min_grid_points=3, max_grid_size=200, n_samples=150, n_test_samples=30
    )
    folder = tmp_path_factory.getbasetemp() / "static_pset"
    return cached_polynomial_set(model, "exact", small, 3, 2, cache_dir=folder)


@pytest.fixture(scope="session")
def polynomial_file(small_polynomial_set, tmp_path_factory):
    """``small_polynomial_set`` saved as JSON, for configs that take a polynomial file."""
    path = tmp_path_factory.getbasetemp() / "static_pset" / "small_exact.json"
    path.write_text(small_polynomial_set.to_json())
    return str(path)


@pytest.fixture
def small_default_set(monkeypatch, small_polynomial_set):
    """``kinematics_provider(model, "polynomial")`` (RealTimeSimulator, emg_control's loop
    timing) takes ``small_polynomial_set`` instead of the model's default set, whose first
    fit on a clean cache (as on CI) takes 20-90 s on 2 cores: the tests using this check
    the polynomial route, not the default set's accuracy."""
    import ocp.kinematics_source

    monkeypatch.setattr(
        ocp.kinematics_source, "cached_polynomial_set", lambda model, mode: small_polynomial_set
    )
    return small_polynomial_set


@pytest.fixture
def install_kind(tmp_path, monkeypatch):
    """Install an in-memory module as an experiment kind, found by listing as a real one is:
    a folder ``<tmp>/kinds/<name>/run.py`` on ``IMC_KINDS_PATH``, whose package, ``run``,
    ``config`` and ``targets`` modules are the given module (``TARGETS`` defaults to ``()``)."""
    import types

    from experiments.core.kinds import KINDS_PATH_ENV

    root = tmp_path / "kinds"

    def install(name: str, module: types.ModuleType) -> None:
        folder = root / name
        folder.mkdir(parents=True, exist_ok=True)
        (folder / "run.py").write_text("# an in-memory kind of the tests\n")
        monkeypatch.setenv(KINDS_PATH_ENV, str(root))
        package = types.ModuleType(f"experiments.kinds.{name}")
        package.__path__ = [str(folder)]
        if not hasattr(module, "TARGETS"):
            module.TARGETS = ()
        monkeypatch.setitem(sys.modules, package.__name__, package)
        for sub in ("run", "config", "targets"):
            monkeypatch.setitem(sys.modules, f"{package.__name__}.{sub}", module)

    return install


@pytest.fixture(scope="session")
def rendered_movement(tmp_path_factory):
    """A tiny movement_cmes result folder (myoelbow, ``elbow.mot``, 11 frames, 1 x K*),
    run without rendering and then drawn by ``experiments render DIR --video --frames 6
    --fps 10``
    (issue 25). Skipped, with the reason, where no OpenGL backend starts."""
    from elbow_movement import ELBOW_RUN, write_elbow_mot

    from experiments.cli import main
    from experiments.reporting.render import RenderError, check_gl

    try:
        check_gl()
    except RenderError as exc:
        pytest.skip(str(exc))
    folder = tmp_path_factory.mktemp("rendered")
    write_elbow_mot(folder)
    (folder / "base.yaml").write_text(ELBOW_RUN.replace("elbow.mot", str(folder / "elbow.mot")))
    assert main(["run", str(folder / "base.yaml"), "--out", str(folder), "--quiet"]) == 0
    result = folder / "base"
    assert not list(result.glob("filmstrip_*"))
    command = ["render", str(result), "--video", "--frames", "6", "--fps", "10", "--quiet"]
    assert main(command) == 0
    return result
