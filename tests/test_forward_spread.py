"""forward_spread: the open-loop forward check under perturbed excitations."""

import numpy as np
import pandas as pd
import pytest

from ocp import build_movement, load_model, load_muscle_parameters
from problems import MovementCMEProblem
from solvers import forward_check, forward_spread, solve_movement


@pytest.fixture(scope="module")
def grasp_any():
    hand = load_model("myohand_r")
    grasp = build_movement(hand, "grasp", rate_hz=20)
    problem = MovementCMEProblem.declare(hand, load_muscle_parameters(hand), grasp, None)
    return problem, solve_movement(problem, method="sequential")


def test_zero_noise_repeats_the_forward_check(grasp_any):
    problem, solution = grasp_any
    nominal = forward_check(problem, solution).mean_deviation()
    spread = forward_spread(problem, solution, noise=0.0, repeats=2)
    assert len(spread) == 2 * len(problem.model.controlled_dofs)
    for _, part in spread.groupby("repeat"):
        np.testing.assert_array_equal(part.mean_abs_dev_pct_rom.to_numpy(), nominal.to_numpy())


def test_noise_changes_the_simulation_reproducibly_by_seed(grasp_any):
    problem, solution = grasp_any
    a = forward_spread(problem, solution, noise=0.05, repeats=2, seed=3)
    pd.testing.assert_frame_equal(a, forward_spread(problem, solution, 0.05, 2, seed=3))
    nominal = forward_check(problem, solution).mean_deviation().to_numpy()
    first = a[a.repeat == 0].mean_abs_dev_pct_rom.to_numpy()
    assert not np.array_equal(first, nominal)  # the perturbation reached the simulation
    other = forward_spread(problem, solution, noise=0.05, repeats=1, seed=4)
    assert not np.array_equal(other.mean_abs_dev_pct_rom.to_numpy(), first)


def test_bad_arguments_name_the_field(grasp_any):
    problem, solution = grasp_any
    with pytest.raises(ValueError, match="forward_spread.noise"):
        forward_spread(problem, solution, noise=-0.1)
    with pytest.raises(ValueError, match="forward_spread.repeats"):
        forward_spread(problem, solution, repeats=0)


def test_spread_findings_tell_chance_from_a_real_difference():
    """Two movements where the OCP tracks worse: on one a perturbed repeat reaches the
    sequential method's tracking (within the noise), on the other none does."""
    from experiments.kinds.movement_cmes.spread import spread_findings, spread_table

    rows, spread = [], []
    cases = {"a": (5.0, 2.0, [1.5, 6.0]), "b": (5.0, 2.0, [4.5, 5.5])}  # ocp, seq, perturbed
    for movement, (ocp, seq, perturbed) in cases.items():
        for method, value in (("ocp", ocp), ("sequential", seq)):
            rows.append((movement, "any", method, "x", True, value))
            values = perturbed if method == "ocp" else [seq, seq]
            spread += [(movement, "any", method, r, "x", v) for r, v in enumerate(values)]
    columns = ["movement", "stiffness", "method", "dof", "controlled", "mean_abs_dev_pct_rom"]
    tracking = pd.DataFrame(rows, columns=columns)
    spread = pd.DataFrame(
        spread, columns=["movement", "stiffness", "method", "repeat", "dof", "mean_abs_dev_pct_rom"]
    )
    table = spread_table(tracking, spread).set_index(["movement", "method"])
    assert table.loc[("a", "ocp"), "perturbed_min"] == 1.5
    assert table.loc[("b", "ocp"), "perturbed_median"] == 5.0
    text = spread_findings(tracking, spread, 0.01)
    assert "worse than the sequential method in 2 of 2 cases; in 1 of them" in text
    assert '- a, "any": OCP 5.00% (perturbed from 1.50%), sequential 2.00%: within' in text
    assert '- b, "any": OCP 5.00% (perturbed from 4.50%), sequential 2.00%: beyond' in text


@pytest.mark.slow  # an end-to-end run of the kind; python -m pytest -m slow
def test_a_movement_run_writes_the_forward_spread_table(tmp_path, capsys):
    from test_cli import _run

    text = (
        "name: tiny\nkind: movement_cmes\nmovements: [grasp]\nstiffness: [any]\n"
        "diagnostics: false\nforward_spread: {repeats: 2}\n"
    )
    code, out = _run(tmp_path, text, capsys)
    assert code == 0, out.err
    folder = tmp_path / "out" / "tiny"
    spread = pd.read_parquet(folder / "forward_spread.parquet")
    assert len(spread) == 2 * 8 and set(spread.method) == {"sequential"}
    assert "open-loop sensitivity" in (folder / "report.md").read_text()
