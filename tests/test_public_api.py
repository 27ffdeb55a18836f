"""The public API: every package lists its names in ``__all__``, each name imports, has a
docstring of its own, and is named by the package docstring (so ``help(package)`` shows
it); the movement path labels its solution by the model's names."""

from __future__ import annotations

import importlib
import inspect
import pydoc

import numpy as np
import pandas as pd
import pytest

PACKAGES = (
    "ocp",
    "ocp.polynomials",
    "ocp.cpg",
    "ocp.emg",
    "ocp.native",
    "problems",
    "solvers",
)


def _exported(package: str) -> list[tuple[str, object]]:
    module = importlib.import_module(package)
    return [(name, getattr(module, name)) for name in module.__all__]


@pytest.mark.parametrize("package", PACKAGES)
def test_every_exported_name_imports_and_has_its_own_docstring(package):
    module = importlib.import_module(package)
    assert module.__all__, f"{package}: empty __all__"
    assert len(set(module.__all__)) == len(module.__all__), f"{package}: duplicate names"
    missing = []
    for name, obj in _exported(package):
        doc = obj.__doc__ or ""
        generated = doc.startswith(f"{getattr(obj, '__name__', name)}(")  # a dataclass's
        inherited = inspect.isclass(obj) and "__doc__" not in vars(obj)
        if not doc.strip() or generated or inherited:
            missing.append(name)
        assert obj.__module__.startswith(package.split(".")[0]), f"{name}: not the toolkit's"
    assert not missing, f"{package}: names without a docstring of their own: {missing}"


@pytest.mark.parametrize("package", PACKAGES)
def test_help_of_a_package_lists_every_exported_name(package):
    module = importlib.import_module(package)
    text = pydoc.render_doc(module, renderer=pydoc.plaintext)
    head = module.__doc__ or ""
    unnamed = [name for name in module.__all__ if f"``{name}``" not in head]
    assert not unnamed, f"{package}: the package docstring does not name {unnamed}"
    unlisted = [name for name in module.__all__ if name not in text]
    assert not unlisted, f"help({package}) does not show {unlisted}"


def test_a_package_exports_are_the_objects_of_their_modules():
    """A re-export is the module's own object (no copy, no wrapper)."""
    import ocp
    import solvers
    from ocp.movements import build_movement
    from solvers.movement import solve_movement

    assert ocp.build_movement is build_movement
    assert solvers.solve_movement is solve_movement


def test_movement_api_docstrings_are_numpy_style():
    import solvers.movement as movement

    for name in ("solve_movement", "forward_check", "check_solves"):
        doc = inspect.getdoc(getattr(movement, name))
        assert "Parameters\n----------" in doc, name
        assert "Returns\n-------" in doc or "Raises\n------" in doc, name


@pytest.fixture(scope="module")
def short_grasp(model):
    """Grasp at 20 Hz (31 frames): the whole movement, coarse frames."""
    from ocp.movements import build_movement
    from ocp.parameters import load_muscle_parameters
    from problems.movement_cme import MovementCMEProblem

    desired = build_movement(model, "grasp", rate_hz=20)
    return MovementCMEProblem.declare(model, load_muscle_parameters(model), desired, 1.0)


def test_a_movement_problem_and_solution_carry_the_model_names(model, short_grasp):
    from solvers.movement import forward_check, solve_movement

    problem = short_grasp
    assert problem.muscle_names == tuple(model.muscle_names)
    assert problem.dof_names == tuple(model.dof_names)
    assert problem.controlled_dofs == tuple(model.controlled_dofs)
    solution = solve_movement(problem, "sequential")
    excitations, activations = solution.excitations, solution.activations
    assert list(excitations.columns) == list(model.muscle_names)
    assert excitations.index.name == "time"
    np.testing.assert_array_equal(excitations.index, problem.desired.time)
    # the named views are the arrays, labelled (and the arrays stay available)
    np.testing.assert_array_equal(excitations.to_numpy(), solution.excitation)
    np.testing.assert_array_equal(activations.to_numpy(), solution.activation)
    name = model.muscle_names[3]
    np.testing.assert_array_equal(activations[name], solution.activation[:, 3])
    assert list(solution.torque_errors.columns) == list(problem.controlled_dofs)
    check = forward_check(problem, solution)
    assert isinstance(check.deviation_pct_rom, pd.DataFrame)
    assert list(check.deviation_pct_rom.columns) == list(model.dof_names)
    # the deviation is |q_sim - q_desired| / ROM in %, recomputed here independently
    j = model.dof_names.index(problem.controlled_dofs[0])
    lo, hi = model.dof_range[j]
    expected = 100 * np.abs(check.simulation.q[:, j] - problem.desired.q[:, j]) / (hi - lo)
    np.testing.assert_allclose(check.deviation_pct_rom.iloc[:, j], expected, rtol=1e-12)
    assert list(check.mean_deviation().index) == list(problem.controlled_dofs)


def test_solve_movement_rejects_unknown_choices(short_grasp):
    from solvers.movement import solve_movement

    with pytest.raises(ValueError, match="method: 'qp'; allowed: sequential, ocp"):
        solve_movement(short_grasp, "qp")
    with pytest.raises(ValueError, match="on_failed: 'ignore'; allowed: raise, count"):
        solve_movement(short_grasp, on_failed="ignore")


def test_a_failed_solve_raises_by_default_and_is_counted_on_request(short_grasp):
    """An unreachable torque under equality tracking makes frames infeasible."""
    from dataclasses import replace

    from solvers.movement import SequentialOptions, solve_movement
    from solvers.result import SolveError

    impossible = replace(short_grasp, tau_inverse=short_grasp.tau_inverse + 1e3)
    options = SequentialOptions(torque_tracking="equality")
    with pytest.raises(
        SolveError,
        match=r"^grasp/neutral stiffness 1 sequential: 31 of 31 frames failed: solver "
        r"'clarabel' returned status 'infeasible'$",
    ):
        solve_movement(impossible, sequential=options)
    counted = solve_movement(impossible, sequential=options, on_failed="count")
    assert counted.failed_solves == len(counted.solves) == 31
