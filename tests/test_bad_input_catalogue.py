"""The bad-input catalogue, part 3 (issue 17: silent wrong results, tracebacks, messages
that named neither file nor field, and item 7, every number bounded).

``CASES`` is one table over all six kinds: each bad input (an override of a small valid
config) must exit with status 2 and one line ``error: ...`` naming the field, and leave
nothing in ``--out``. These fail in validation, before anything is loaded, so each case
takes milliseconds (``main`` is called in-process). The runtime cases below them (input
files, the posture grid, every muscle excluded) load the model once and fail before the
first solve. Every case is a row of the catalogue in docs/experiments.md.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from experiments.cli import main

BASE = {
    "static_postures": "name: sp\nkind: static_postures\nn_postures: 10\n"
    "kinematics: exact\nstiffness_derivative: central_difference\n",  # no polynomial fit
    "movement_cmes": "name: mv\nkind: movement_cmes\nmovements: [grasp]\nstiffness: [1]\n",
    "polynomials": "name: po\nkind: polynomials\n",
    "cpg_analysis": "name: ca\nkind: cpg_analysis\nanalyses: [asymmetry]\n",
    "cpg_fit": "name: cf\nkind: cpg_fit\n",
    "emg_control": "name: em\nkind: emg_control\nmovements: [grasp]\ntrace_movement: grasp\n",
    "ocp_solvers": "name: os\nkind: ocp_solvers\n",
    "opensim_fitter": "name: of\nkind: opensim_fitter\n",
}


def _bundled_base(kind: str) -> str:
    """The base of a kind the table does not list: its first bundled experiment file, else
    its defaults, so that a new kind needs no row here (docs/design.md, "Adding an
    experiment kind"); ``test_every_base_of_the_table_is_valid`` checks it as any row."""
    from experiments.core.config import read_yaml
    from experiments.core.experiment_files import bundled_experiments

    for path in bundled_experiments():
        if read_yaml(path).get("kind") == kind:
            return path.read_text()
    return f"name: {kind}\nkind: {kind}\n"


def _with_every_kind(base: dict[str, str]) -> dict[str, str]:
    from experiments.core.kinds import kind_names

    return base | {k: _bundled_base(k) for k in kind_names() if k not in base}


BASE = _with_every_kind(BASE)

# (kind, --set override, text the one error line must contain)
CASES = [
    # static_postures: silent wrong results and tracebacks of issue 17
    ("static_postures", "n_postures=1000000000000", "field 'n_postures'"),  # was: full grid
    ("static_postures", "n_postures=1e12", "field 'n_postures'"),  # a string in YAML 1.1
    ("static_postures", "weights.metabolic=1e308", "field 'weights.metabolic'"),  # NaN objectives
    ("static_postures", "weights.torque=.inf", "field 'weights.torque'"),
    ("static_postures", "weights.torque=0", "field 'weights.torque'"),
    ("static_postures", "weights.stiffness=-1", "field 'weights.stiffness'"),
    ("static_postures", "weights.stiffness=.nan", "field 'weights.stiffness'"),
    ("static_postures", "seed=100000000000000000000", "field 'seed'"),
    ("static_postures", "seed=-1", "field 'seed'"),
    ("static_postures", "chunk_size=1000000000", "field 'chunk_size'"),
    ("static_postures", "reference_postures=1000000000", "field 'reference_postures'"),
    ("static_postures", "derivative_postures=1000000000", "field 'derivative_postures'"),
    ("static_postures", "derivative_postures=-1", "field 'derivative_postures'"),
    ("static_postures", "figure_sample=1000000000000", "field 'figure_sample'"),
    ("static_postures", "n_levels=10", "field 'n_levels'"),
    ("static_postures", "level_fraction=2", "field 'level_fraction'"),
    ("static_postures", "stiffness_levels=[any, 100]", "field 'stiffness_levels'"),
    ("static_postures", "executor.workers=100000", "field 'executor.workers'"),
    # movement_cmes
    ("movement_cmes", "stiffness=[.inf]", "field 'stiffness.0'"),
    ("movement_cmes", "stiffness=[.nan]", "field 'stiffness.0'"),
    ("movement_cmes", "stiffness=[11]", "field 'stiffness.0'"),
    ("movement_cmes", "weights.metabolic=1e308", "field 'weights.metabolic'"),
    ("movement_cmes", "seed=100000000000000000000", "field 'seed'"),
    ("movement_cmes", "joint_damping_scale=1.0e9", "field 'joint_damping_scale'"),
    ("movement_cmes", "ocp.tol=0", "field 'ocp.tol'"),
    ("movement_cmes", "ocp.fallback_tol=2", "field 'ocp.fallback_tol'"),
    ("movement_cmes", "ocp.max_iter=1000000000", "field 'ocp.max_iter'"),
    ("movement_cmes", "ocp.substeps=1000", "field 'ocp.substeps'"),
    ("movement_cmes", "ocp.smoothing=.inf", "field 'ocp.smoothing'"),
    ("movement_cmes", "ocp.drift_weight=1.0e9", "field 'ocp.drift_weight'"),
    ("movement_cmes", "ocp.prior_weight=-1", "field 'ocp.prior_weight'"),
    ("movement_cmes", "ocp.excitation_weight=1.0e300", "field 'ocp.excitation_weight'"),
    ("movement_cmes", "ocp.stall_window=1000000000", "field 'ocp.stall_window'"),
    ("movement_cmes", "controlled_dofs=[]", "field 'controlled_dofs'"),
    # polynomials: 'zero-size array' for muscles: []
    ("polynomials", "muscles=[]", "field 'muscles'"),
    ("polynomials", "sampling.n_samples=1000000000", "field 'sampling.n_samples'"),
    ("polynomials", "max_power_length=20", "field 'max_power_length'"),
    ("polynomials", "sampling.outlier_z=.inf", "field 'sampling.outlier_z'"),
    # cpg_analysis: NaN/inf tables and MemoryErrors
    ("cpg_analysis", "asym_span=5", "field 'asym_span'"),
    ("cpg_analysis", "hip_width=.inf", "field 'hip_width'"),
    ("cpg_analysis", "throughput_sets=10000000000000", "field 'throughput_sets'"),
    ("cpg_analysis", "velocity_inputs=1000000", "field 'velocity_inputs'"),
    ("cpg_analysis", "precision_cycle=3", "field 'precision_cycle'"),  # f(a), f(b) signs
    ("cpg_analysis", "reference_digits=100000", "field 'reference_digits'"),
    # cpg_fit
    ("cpg_fit", "nlp_starts=1000000", "field 'nlp_starts'"),
    ("cpg_fit", "nlp_max_multiplier=.inf", "field 'nlp_max_multiplier'"),
    ("cpg_fit", "scipy.niter=1000000", "field 'scipy.niter'"),
    # opensim_fitter: "OpenSim orders, 1..9" said, not checked
    ("opensim_fitter", "opensim_orders=[10]", "field 'opensim_orders.0'"),
    ("opensim_fitter", "opensim_orders=[0]", "field 'opensim_orders.0'"),
    # emg_control: MemoryError, OverflowError, the EMG filter band, movements
    ("emg_control", "subject.rest_s=1.0e9", "field 'subject.rest_s'"),
    ("emg_control", "subject.rate_hz=.inf", "field 'subject.rate_hz'"),
    ("emg_control", "subject.rate_hz=100", "field 'subject.rate_hz'"),  # Wn[0] < Wn[1]
    ("emg_control", "movements=[juggle]", "field 'movements'"),  # blamed trace_movement
    ("emg_control", "stiffness=1.0e9", "field 'stiffness'"),
    ("emg_control", "weights.metabolic=1e308", "field 'weights.metabolic'"),
    ("emg_control", "processing.lowpass_hz=1.0e6", "field 'processing.lowpass_hz'"),
    ("emg_control", "timing.decoder_frames=1000000000", "field 'timing.decoder_frames'"),
    ("emg_control", "regression.bound=.inf", "field 'regression.bound'"),
]


def _run(tmp_path: Path, text: str, *extra: str) -> int:
    path = tmp_path / "exp.yaml"
    path.write_text(text)
    return main(["run", str(path), "--out", str(tmp_path / "out"), "--quiet", *extra])


def _one_error_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    return lines[0]


def _nothing_written(tmp_path: Path) -> bool:
    out = tmp_path / "out"
    return not out.exists() or not any(out.iterdir())


@pytest.mark.parametrize(("kind", "override", "expected"), CASES, ids=[c[1] for c in CASES])
def test_a_bad_number_exits_2_with_one_line_naming_the_field(
    tmp_path, capsys, kind, override, expected
):
    code = _run(tmp_path, BASE[kind], "--set", override)
    line = _one_error_line(capsys.readouterr().err)
    assert code == 2, line
    assert expected in line
    assert _nothing_written(tmp_path)


@pytest.mark.parametrize("kind", list(BASE))
def test_every_base_of_the_table_is_valid(kind, tmp_path, capsys):
    """The table tests the override, not a broken base."""
    (tmp_path / "exp.yaml").write_text(BASE[kind])
    assert main(["validate", str(tmp_path / "exp.yaml")]) == 0, capsys.readouterr().err


def test_every_numeric_field_of_every_kind_is_bounded_both_ways():
    """Item 7: each int or float field carries a lower and an upper bound (so that
    ``schema`` can state them), or a validator that checks each value (the lists of
    levels and repetitions, checked against the model, the subject or the other fields)."""
    import typing

    import annotated_types as at
    from pydantic import BaseModel

    from experiments.core.kinds import kind_module

    checked_by_validators = {
        "static_postures": {"levels", "stiffness_levels"},
        "movement_cmes": {"stiffness", "solver_options"},
        "ocp_solvers": {"stiffness"},
        "opensim_fitter": {"opensim_orders"},  # each order in [1, 9]: [opensim_orders=[10]]
        "emg_control": {
            "processing.threshold.value",
            "processing.threshold.quiet_segment_s",
            "test_repetitions",
            "sweep.levels",
        },
    }
    for kind in BASE:  # {dof: value}: checked against the model's joint ranges at load
        checked_by_validators.setdefault(kind, set()).add("held_posture")

    def numeric(ann) -> bool:  # int or float anywhere in the annotation (list[float], ...)
        return ann in (int, float) or any(numeric(a) for a in typing.get_args(ann))

    def fields(model: type[BaseModel], prefix: str = ""):
        for name, field in model.model_fields.items():
            ann = field.annotation
            sub = [a for a in (ann, *typing.get_args(ann)) if isinstance(a, type)]
            models = [a for a in sub if issubclass(a, BaseModel)]
            if models:
                yield from fields(models[0], f"{prefix}{name}.")
            elif numeric(ann):
                yield prefix + name, field

    unbounded = []
    for kind in BASE:
        config = kind_module(kind).Config
        for name, field in fields(config):
            low = any(isinstance(m, at.Ge | at.Gt) for m in field.metadata)
            high = any(isinstance(m, at.Le | at.Lt) for m in field.metadata)
            if not (low and high) and name not in checked_by_validators.get(kind, set()):
                unbounded.append(f"{kind}.{name}")
    assert not unbounded, f"numeric fields without both bounds: {unbounded}"


# ------------------------------------------------------------------ files that are not text


def test_a_yaml_file_that_is_not_utf8_names_the_file(tmp_path, capsys):
    (tmp_path / "latin1.yaml").write_bytes(b"name: x\nkind: cpg_analysis\ndescription: caf\xe9\n")
    assert main(["validate", str(tmp_path / "latin1.yaml")]) == 2
    line = _one_error_line(capsys.readouterr().err)
    assert "latin1.yaml: not UTF-8 text (byte 0xe9 at position" in line


@pytest.fixture(scope="module")
def table_text() -> str:
    from ocp.parameters import DATA_DIR

    return (DATA_DIR / "muscles_myohand_r.csv").read_text()


@pytest.mark.parametrize(
    ("content", "expected"),
    [
        ("bad cell", "muscle_table: {path}: f_max_n of muscle 'ECRL_r' is 'abc', not a number"),
        ("empty", "muscle_table: {path}: empty (no header line of column names)"),
        ("latin-1", "muscle_table: {path}: not UTF-8 text (byte 0xe9 at position"),
        ("ragged", "muscle_table: {path}: not a valid CSV table"),
    ],
)
def test_a_bad_muscle_table_names_the_field_the_file_and_the_cell(
    model, table_text, tmp_path, content, expected
):
    from ocp.input_files import InputFileError
    from ocp.parameters import load_muscle_parameters

    path = tmp_path / "muscles.csv"
    lines = table_text.splitlines()
    data = {
        "bad cell": table_text.replace(",337.3,", ",abc,", 1).encode(),
        "empty": b"",
        "latin-1": ("\n".join(lines[:2]) + ",caf\xe9\n").encode("latin-1"),
        "ragged": ("\n".join(lines[:3]) + ",1,2,3\n").encode(),
    }[content]
    path.write_bytes(data)
    with pytest.raises(InputFileError) as err:
        load_muscle_parameters(model, path)
    message = str(err.value)
    assert message.startswith(expected.format(path=path)), message
    assert "\n" not in message


def test_a_bad_muscle_table_through_the_cli(tmp_path, capsys, table_text):
    (tmp_path / "m.csv").write_text(table_text.replace(",337.3,", ",abc,", 1))
    code = _run(tmp_path, BASE["movement_cmes"] + f"muscle_table: {tmp_path / 'm.csv'}\n")
    assert code == 2
    assert "f_max_n of muscle 'ECRL_r' is 'abc', not a number" in _one_error_line(
        capsys.readouterr().err
    )
    assert _nothing_written(tmp_path)


def test_bad_emg_recordings_name_the_file_and_the_cell(tmp_path):
    from ocp.emg.processing import EMGError, read_channel_map, read_emg_csv
    from ocp.emg.synthetic import channel_map

    mapping = channel_map()
    header = "time," + ",".join(mapping.channels)
    row = ",".join(["0.1"] * len(mapping.channels))
    cases = {
        "cell.csv": (f"{header}\n0.0,{row}\n0.001,{row.replace('0.1', 'x', 1)}\n", "is 'x'"),
        "time.csv": (f"{header}\n0.0,{row}\nsoon,{row}\n", "time of data row 2 is 'soon'"),
        "empty.csv": ("", "empty (no header line"),
        "steps.csv": (f"{header}\n0.0,{row}\n0.001,{row}\n0.5,{row}\n", "uniformly spaced"),
    }
    for name, (text, expected) in cases.items():
        (tmp_path / name).write_text(text)
        with pytest.raises(EMGError if name == "steps.csv" else ValueError) as err:
            read_emg_csv(tmp_path / name, mapping)
        assert str(err.value).startswith(f"recordings: {tmp_path / name}"), str(err.value)
        assert expected in str(err.value)
    (tmp_path / "latin1.csv").write_bytes(b"channel,muscle\nFDS,caf\xe9\n")
    with pytest.raises(ValueError, match=r"recordings: .*latin1.csv: not UTF-8 text"):
        read_channel_map(tmp_path / "latin1.csv")
    (tmp_path / "map.csv").write_text("channel,muscle,sources\nFDS,FDS,FDS2_r:heavy\n")
    with pytest.raises(EMGError, match=r"recordings: .*map.csv: sources 'FDS2_r:heavy'"):
        read_channel_map(tmp_path / "map.csv")


@pytest.mark.parametrize(
    ("content", "expected"),
    [
        (b"[1, 2]", "expected a PolynomialSet object"),
        (b"", "not valid JSON"),
        (b"\xff{", "not UTF-8 text (byte 0xff at position 0)"),
        (None, "polynomial_file: no such file"),
    ],
)
def test_a_bad_polynomial_file_names_the_field(tmp_path, content, expected):
    from experiments.kinds.static_postures.config import read_polynomial_file
    from ocp.input_files import InputFileError

    path = tmp_path / "p.json"
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(InputFileError) as err:
        read_polynomial_file(str(path))
    assert str(err.value).startswith("polynomial_file: ") and expected in str(err.value)


# ---------------------------------------------------------------- runtime bounds and crashes

SMALL_SWEEP = (
    "name: sp\nkind: static_postures\nn_postures: 10\nchunk_size: 10\nreference_postures: 0\n"
    "figure_sample: 100\nstiffness_levels: [1]\nexecutor: {workers: 1}\n"
)


def test_n_postures_beyond_the_grid_is_rejected(tmp_path, capsys, polynomial_file):
    text = SMALL_SWEEP + f"polynomial_file: {polynomial_file}\nchunk_dir: {tmp_path / 'ch'}\n"
    code = _run(tmp_path, text, "--set", "n_postures=390626")
    line = _one_error_line(capsys.readouterr().err)
    assert code == 2
    assert "n_postures: 390626 is more than the grid's 390625 postures" in line
    assert _nothing_written(tmp_path)


def test_central_difference_rows_of_no_postures(model, params, kinematics):
    """``derivative_postures: 0`` crashed in ``central_difference_rows`` ("cannot reshape
    array of size 0"): no postures give rows with no postures."""
    from problems.static_cme import central_difference_rows

    c = model.controlled_index
    q = np.zeros((0, len(model.dof_names)))
    rows = central_difference_rows(
        kinematics, params, q, np.zeros((0, len(c))), c, model.range_of_motion
    )
    assert rows.torque_matrix.shape == (0, len(c), len(model.muscle_names))
    assert rows.stiffness_matrix.shape == rows.torque_matrix.shape


@pytest.mark.slow  # a whole small static run (figures, report); python -m pytest -m slow
def test_derivative_postures_zero_skips_the_comparison(tmp_path, capsys, polynomial_file):
    """``derivative_postures: 0`` is allowed by the schema; it crashed with "cannot reshape
    array of size 0"; now the comparison is skipped and the run completes."""
    text = SMALL_SWEEP + f"polynomial_file: {polynomial_file}\nchunk_dir: {tmp_path / 'ch'}\n"
    code = _run(tmp_path, text, "--set", "derivative_postures=0")
    assert code == 0, capsys.readouterr().err
    folder = tmp_path / "out" / "sp"
    assert (folder / "static_cmes.parquet").is_file()
    assert not (folder / "stiffness_derivative.parquet").exists()


def test_excluding_every_muscle_is_rejected(tmp_path, capsys, model):
    """It gave 151 'optimal' frames of zero activation."""
    muscles = ", ".join(model.muscle_names)
    code = _run(tmp_path, BASE["movement_cmes"], "--set", f"exclude_muscles=[{muscles}]")
    line = _one_error_line(capsys.readouterr().err)
    assert code == 2
    assert "exclude_muscles: all 39 muscles excluded" in line
    assert _nothing_written(tmp_path)


# ------------------------------------------------------------- non-finite solves never succeed


def test_a_solve_result_with_a_non_finite_objective_or_solution_is_a_failure():
    from solvers.result import SolveError, SolveResult

    ok = SolveResult(np.ones(3), "optimal", True, "clarabel", objective=1.0)
    assert ok.success and ok.message == ""
    nan_objective = SolveResult(np.ones(3), "optimal", True, "clarabel", objective=math.nan)
    assert not nan_objective.success and nan_objective.message == "objective is nan"
    inf_x = SolveResult(np.array([1.0, np.inf, np.nan]), "Solve_Succeeded", True, "ipopt", 0.0)
    assert not inf_x.success and "solution has 2 non-finite entries" in inf_x.message
    assert "objective is nan" in str(SolveError(nan_objective, "frame 3"))
    failed = SolveResult(np.full(3, np.nan), "error", False, "ipopt", message="crash")
    assert failed.message == "crash"  # a failure keeps its own message


@pytest.mark.parametrize("solver", ["native", "bvls"])
def test_a_batch_whose_objectives_overflow_is_counted_as_failed(solver):
    """Finite data whose squares overflow: the backends reported 'optimal' with inf or NaN
    objectives (as weights.metabolic = 1e308 did in static_postures)."""
    from solvers.batch_qp import check_batch_solver, solve_box_lsq_batch

    if solver == "native":
        try:
            check_batch_solver("native")
        except ValueError:
            pytest.skip("no C compiler")
    rng = np.random.default_rng(0)
    matrix, target = rng.standard_normal((3, 6, 4)), rng.standard_normal((3, 6))
    good = solve_box_lsq_batch(matrix, target, solver=solver)
    assert good.success.all() and np.isfinite(good.objective).all()
    with np.errstate(all="ignore"):
        huge = solve_box_lsq_batch(1e160 * matrix, 1e160 * target, solver=solver)
    assert not huge.success.any()
    assert set(huge.status) == {"non_finite"}


def test_an_unknown_detail_movement_names_its_own_field(tmp_path, capsys):
    """``detail_movements=[juggle]`` was ignored, then blamed on ``movements``."""
    code = _run(tmp_path, BASE["movement_cmes"], "--set", "detail_movements=[juggle]")
    line = _one_error_line(capsys.readouterr().err)
    assert code == 2
    assert "field 'detail_movements': unknown movement 'juggle'" in line
    assert _nothing_written(tmp_path)


# ------------------------------------------- a name or level given twice (issue 26 item 4)

#: (kind, --set override, the field the one line names): every list of names or levels,
#: in every kind, holds each item once (``experiments.core.config.repeated_item``, one check
#: of every list field); ``controlled_dofs=[r_elbow_flex, r_elbow_flex]`` used to double
#: the QP objective and the rows of tracking, torque_error and stiffness, with exit 0
REPEATED = [
    ("movement_cmes", "controlled_dofs=[mcp2_flexion_r, mcp2_flexion_r]", "controlled_dofs"),
    ("movement_cmes", "held_dofs=[mcp5_flexion_r, mcp5_flexion_r]", "held_dofs"),
    ("movement_cmes", "exclude_muscles=[FDS2_r, FDS2_r]", "exclude_muscles"),
    ("movement_cmes", "movements=[grasp, grasp]", "movements"),
    ("movement_cmes", "stiffness=[1, 1.0]", "stiffness"),
    ("movement_cmes", "methods=[sequential, sequential]", "methods"),
    ("movement_cmes", "detail_movements=[grasp, grasp]", "detail_movements"),
    ("polynomials", "muscles=[FDS2_r, FDS2_r]", "muscles"),
    ("polynomials", "modes=[exact, exact]", "modes"),
    ("polynomials", "sampling.hold_dofs=[pro_sup, pro_sup]", "sampling.hold_dofs"),
    ("static_postures", "levels={flexion_r: [0, 0, 0.1, 0.2, 0.3]}", "levels.flexion_r"),
    ("cpg_analysis", "analyses=[asymmetry, asymmetry]", "analyses"),
    ("emg_control", "test_repetitions=[9, 9]", "test_repetitions"),
    ("ocp_solvers", "solvers=[ipopt, ipopt]", "solvers"),
    ("ocp_solvers", "movements=[grasp, grasp]", "movements"),
    ("opensim_fitter", "opensim_orders=[5, 5]", "opensim_orders"),
    (
        "opensim_fitter",
        "ours=[{mode: exact, max_power_length: 6, max_power_moment_arm: 5},"
        " {mode: exact, max_power_length: 6, max_power_moment_arm: 5}]",
        "ours",
    ),
]


@pytest.mark.parametrize(("kind", "override", "field"), REPEATED, ids=[c[1] for c in REPEATED])
def test_a_name_or_level_given_twice_is_rejected(tmp_path, capsys, kind, override, field):
    (tmp_path / "exp.yaml").write_text(BASE[kind])
    assert main(["validate", str(tmp_path / "exp.yaml"), "--set", override]) == 2
    line = _one_error_line(capsys.readouterr().err)
    assert f"field '{field}': " in line and "is given twice" in line, line
    assert _run(tmp_path, BASE[kind], "--set", override) == 2
    assert _one_error_line(capsys.readouterr().err) == line
    assert _nothing_written(tmp_path)


@pytest.mark.parametrize(
    ("override", "field"),
    [
        ("controlled_dofs=[flexion_r, flexion]", "controlled_dofs"),
        ("held_dofs=[mcp5_flexion, mcp5_flexion_r]", "held_dofs"),
    ],
)
def test_a_dof_and_its_alias_are_one_dof_given_twice(tmp_path, capsys, override, field):
    """``flexion`` resolves to ``flexion_r`` on myohand_r (``MusculoskeletalModel.resolve_dof``):
    the two are one DOF named twice, by validate and by run alike."""
    (tmp_path / "exp.yaml").write_text(BASE["movement_cmes"])
    assert main(["validate", str(tmp_path / "exp.yaml"), "--set", override]) == 2
    validated = _one_error_line(capsys.readouterr().err)
    assert f"field '{field}': " in validated and "name the same DOF" in validated, validated
    assert _run(tmp_path, BASE["movement_cmes"], "--set", override) == 2
    assert _one_error_line(capsys.readouterr().err) == validated
    assert _nothing_written(tmp_path)


def test_repeated_item_looks_into_every_list_at_any_depth():
    """The one generic check: lists in nested models, in mappings and in lists of models;
    numbers by value; a field marked ``repeats_allowed`` (one value per channel) is left."""
    from pydantic import BaseModel, Field

    from experiments.core.repeats import REPEATS_ALLOWED, repeated_item

    class Inner(BaseModel):
        names: list[str] = []
        per_channel: list[float] = Field([], json_schema_extra={REPEATS_ALLOWED: True})

    class Outer(BaseModel):
        inner: Inner = Inner()
        levels: dict[str, list[float]] = {}
        entries: list[Inner] = []

    assert repeated_item(Outer(inner=Inner(names=["a", "b"], per_channel=[1, 1]))) is None
    loc, message = repeated_item(Outer(inner=Inner(names=["a", "b", "a"])))
    assert loc == ("inner", "names", 2) and message.startswith("'a' is given twice (items 0 and 2)")
    assert repeated_item(Outer(levels={"x": [0.5, 1, 1.0]}))[0] == ("levels", "x", 2)
    assert repeated_item(Outer(entries=[Inner(names=["a"]), Inner(names=["a"])]))[0] == (
        "entries",
        1,
    )
    assert repeated_item(Outer(entries=[Inner(names=["q", "q"])]))[0] == ("entries", 0, "names", 1)
