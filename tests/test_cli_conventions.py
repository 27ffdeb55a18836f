"""CLI conventions (issue 17 items 2 and 3): one validation pass shared by ``validate`` and
``run``, ``--set`` errors naming the override, ``--overwrite``, the exit codes, a light
``list``, ``--help`` without RST, ``schema`` in words, ``compare`` in detail, and
``dof_index`` of one name."""

from __future__ import annotations

import errno
import json
import subprocess
import sys
import types
from pathlib import Path
from typing import Annotated, Literal

import pandas as pd
import pytest
from pydantic import BaseModel, Field

from experiments.cli import EXIT_CODES, main
from experiments.core import kinds as registry
from experiments.core.config import ConfigError, ExperimentConfig
from experiments.core.schema import describe, human_type

ROOT = Path(__file__).resolve().parent.parent
GRASP = "name: tiny\nkind: movement_cmes\nmovements: [grasp]\nstiffness: [1]\ndiagnostics: false\n"


def _one_error_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    return lines[0]


# ------------------------------------------------------------ one validation pass

#: (field override, what the one line says): each is rejected by validate, before solving
NAME_CASES = {
    "model": ("model=myohand_q", "field 'model': unknown model 'myohand_q'"),
    "movement": ("movements=[juggle]", "field 'movements': unknown movement 'juggle'"),
    "variant": ("movements=[grasp/upside_down]", "has an unknown variant 'upside_down'"),
    "dof": ("controlled_dofs=[wrist]", "field 'controlled_dofs': unknown dof 'wrist'"),
    "muscle": ("exclude_muscles=[FCX_r]", "field 'exclude_muscles': unknown muscle 'FCX_r'"),
    "muscle table": ("muscle_table=/nope.csv", "field 'muscle_table': no such file /nope.csv"),
    "detail movement": (
        "detail_movements=[wrist_fe]",
        "field 'detail_movements': 'wrist_fe/neutral' is not in movements",
    ),
    "solver": ("solver=gurobi", "field 'solver'"),
    "solver option": ("solver_options={no_such_option: 1}", "field 'solver_options'"),
}


@pytest.mark.parametrize("case", list(NAME_CASES))
def test_validate_rejects_what_run_rejects_with_the_same_line(tmp_path, capsys, monkeypatch, case):
    """``validate`` used to say "valid" for an unknown model, movement, DOF or muscle, and
    ``run`` failed 7-10 s later. Now both run the same pass first: the same line, exit 2,
    and ``run`` never starts the kind (nor creates ``--out``)."""
    import experiments.kinds.movement_cmes.run as kind

    monkeypatch.setattr(kind, "run", lambda config, ctx: pytest.fail("the experiment ran"))
    override, expected = NAME_CASES[case]
    (tmp_path / "g.yaml").write_text(GRASP)
    assert main(["validate", "g.yaml", "--set", override]) == 2
    validated = _one_error_line(capsys.readouterr().err)
    assert expected in validated
    assert validated.startswith(f"error: --set {override}: ")  # names the override
    out = tmp_path / "out"
    assert main(["run", "g.yaml", "--out", str(out), "--quiet", "--set", override]) == 2
    assert _one_error_line(capsys.readouterr().err) == validated
    assert not out.exists()


def test_a_posture_outside_the_range_is_caught_by_validate(tmp_path, capsys, polynomial_file):
    (tmp_path / "sp.yaml").write_text(
        "name: sp\nkind: static_postures\n"
        "levels: {mcp2_flexion_r: [0, 0.5, 1, 1.2, 3.0]}\n"
        f"polynomial_file: {polynomial_file}\n"
    )
    assert main(["validate", "sp.yaml"]) == 2
    line = _one_error_line(capsys.readouterr().err)
    assert line.startswith("error: sp.yaml, line 3: field 'levels.mcp2_flexion_r': 0..3 is outside")
    assert (
        main(["validate", "sp.yaml", "--set", "levels={flexion_x: [0, 0.1, 0.2, 0.3, 0.4]}"]) == 2
    )
    assert "field 'levels': unknown DOF 'flexion_x'" in _one_error_line(capsys.readouterr().err)


@pytest.mark.slow  # end to end; moved out of the default run (< 4 min on 2 cores)
def test_validate_checks_files_exist_and_parse(tmp_path, capsys):
    (tmp_path / "list.json").write_text("[1, 2]")
    (tmp_path / "bad.csv").write_text("muscle,nothing\nFDS2_r,1\n")
    cases = {
        "static_postures.yaml": [
            ("polynomial_file=/nope.json", "field 'polynomial_file': no such file /nope.json"),
            (f"polynomial_file={tmp_path / 'list.json'}", "expected a PolynomialSet object"),
        ],
        "grasp.yaml": [(f"muscle_table={tmp_path / 'bad.csv'}", "missing columns")],
        "emg_control.yaml": [
            (f"recordings={tmp_path / 'none'}", "field 'recordings':"),
            (f"recordings={tmp_path}", "has no mapping.csv"),
        ],
        "polynomials.yaml": [
            ("muscles=[FCX_r]", "field 'muscles': unknown muscle 'FCX_r'"),
            ("sampling.hold_dofs=[wrist]", "field 'sampling.hold_dofs': unknown dof 'wrist'"),
        ],
    }
    for name, overrides in cases.items():
        for override, expected in overrides:
            assert main(["validate", name, "--set", override]) == 2, override
            line = _one_error_line(capsys.readouterr().err)
            assert line.startswith(f"error: --set {override}: ") and expected in line, line


def test_a_check_error_in_the_file_names_its_line(tmp_path, capsys):
    (tmp_path / "g.yaml").write_text(GRASP + "exclude_muscles:\n  - FDS2_r\n  - FCX_r\n")
    assert main(["validate", "g.yaml"]) == 2
    line = _one_error_line(capsys.readouterr().err)
    assert line.startswith("error: g.yaml, line 6: field 'exclude_muscles': unknown muscle")


# ------------------------------------------------------------ --set errors


def test_set_errors_name_the_override_not_a_file_line(capsys):
    """``--set stiffness=[-1]`` used to report "grasp.yaml, line 11"."""
    cases = {
        "stiffness=[-1]": "field 'stiffness.0': -1 is not allowed",
        "ocp.max_iter=0": "field 'ocp.max_iter': Input should be greater than or equal to 1",
        "ocp={max_iter: abc}": "field 'ocp.max_iter'",
        "weights.stiffness=-1": "field 'weights.stiffness'",
    }
    for override, expected in cases.items():
        assert main(["validate", "grasp.yaml", "--set", override]) == 2
        line = _one_error_line(capsys.readouterr().err)
        assert line.startswith(f"error: --set {override}: {expected}"), line
        assert "line " not in line.split(": field")[0]
    # the last override of a field is the one named; another field's error names the file
    assert main(["validate", "grasp.yaml", "--set", "seed=1", "--set", "seed=-1"]) == 2
    assert _one_error_line(capsys.readouterr().err).startswith("error: --set seed=-1: ")


# ------------------------------------------------------------ a toy kind: fast runs


def _toy_kind(body=None) -> types.ModuleType:
    """A kind that writes one table (and, with ``body``, does that first)."""
    module = types.ModuleType("toy_cli_kind")

    class Config(ExperimentConfig):
        kind: Literal["toy"]
        n: int = Field(3, ge=1, le=1000)
        resume: bool = False

    def run(config, ctx) -> None:
        if body is not None:
            body(config, ctx)
        ctx.write_table("squares", pd.DataFrame({"x": range(config.n)}).assign(y=lambda d: d.x**2))

    module.Config, module.run = Config, run
    return module


@pytest.fixture
def toy(tmp_path, install_kind):
    """Install a toy kind; returns a function that installs another body."""

    def install(body=None):
        install_kind("toy", _toy_kind(body))

    install()
    (tmp_path / "toy.yaml").write_text("name: toy\nkind: toy\nn: 4\n")
    return install


def test_run_refuses_an_existing_result_folder_without_overwrite(tmp_path, capsys, toy):
    out = tmp_path / "out"
    assert main(["run", "toy.yaml", "--out", str(out), "--quiet"]) == 0
    capsys.readouterr()
    first = (out / "toy" / "manifest.json").read_text()
    assert main(["run", "toy.yaml", "--out", str(out), "--quiet", "--set", "n=7"]) == 2
    line = _one_error_line(capsys.readouterr().err)
    assert str(out / "toy") in line and "--overwrite" in line
    assert (out / "toy" / "manifest.json").read_text() == first  # untouched
    assert len(pd.read_parquet(out / "toy" / "squares.parquet")) == 4
    code = main(["run", "toy.yaml", "--out", str(out), "--quiet", "--set", "n=7", "--overwrite"])
    assert code == 0
    assert len(pd.read_parquet(out / "toy" / "squares.parquet")) == 7
    assert not [p.name for p in out.iterdir() if p.name.startswith(".")]
    # --resume is no licence to overwrite; after an interrupted run (no folder) it runs
    assert main(["run", "toy.yaml", "--out", str(out), "--quiet", "--resume"]) == 2
    assert "--overwrite" in _one_error_line(capsys.readouterr().err)
    assert main(["run", "toy.yaml", "--out", str(tmp_path / "other"), "--quiet", "--resume"]) == 0
    config = (tmp_path / "other" / "toy" / "config.yaml").read_text()
    assert "resume: true" in config
    code = main(["run", "toy.yaml", "--out", str(out), "--quiet", "--resume", "--overwrite"])
    assert code == 0


def test_a_concurrent_run_that_finished_first_is_not_overwritten(tmp_path, capsys, toy):
    """The check before the run and the swap agree: a folder that appeared while this run
    ran (another run of the same name finished first) is kept without --overwrite."""
    out = tmp_path / "out"

    def other_run_finishes_first(config, ctx):
        folder = out / "toy"
        folder.mkdir()
        (folder / "manifest.json").write_text(OURS)
        (folder / "config.yaml").write_text("name: toy\n")

    toy(other_run_finishes_first)
    assert main(["run", "toy.yaml", "--out", str(out), "--quiet"]) == 2
    assert "--overwrite" in _one_error_line(capsys.readouterr().err)
    assert (out / "toy" / "manifest.json").read_text() == OURS
    assert sorted(p.name for p in out.iterdir()) == ["toy"]


OURS = json.dumps({"toolkit": "inverse-motor-control", "files": ["manifest.json", "config.yaml"]})


@pytest.mark.parametrize(
    "manifest",
    [
        "",  # empty files, as in issue 26 item 8
        "{}",  # parses, names nobody
        '{"toolkit": "something-else", "files": ["important.c"]}',
        OURS,  # ours, but important.c is not among its files
    ],
)
def test_overwrite_never_deletes_what_the_toolkit_did_not_write(tmp_path, capsys, toy, manifest):
    """``--overwrite`` used to delete any folder holding manifest.json and config.yaml,
    with an ``important.c`` beside them."""
    folder = tmp_path / "out" / "toy"
    folder.mkdir(parents=True)
    (folder / "manifest.json").write_text(manifest)
    (folder / "config.yaml").write_text("")
    (folder / "important.c").write_text("int main(void) { return 0; }\n")
    before = {p.name: p.read_bytes() for p in folder.iterdir()}
    code = main(["run", "toy.yaml", "--out", str(tmp_path / "out"), "--quiet", "--overwrite"])
    assert code == 2
    line = _one_error_line(capsys.readouterr().err)
    assert ("important.c" in line) if manifest == OURS else ("not a result folder" in line), line
    assert {p.name: p.read_bytes() for p in folder.iterdir()} == before
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["toy"]


def test_overwrite_replaces_a_result_folder_the_toolkit_wrote_old_or_new(tmp_path, capsys, toy):
    """The manifest lists every file of the folder; a folder written before that list (its
    files derived from ``tables``/``figures``) is replaced too, unless it holds more."""
    out = tmp_path / "out"
    assert main(["run", "toy.yaml", "--out", str(out), "--quiet"]) == 0
    manifest = json.loads((out / "toy" / "manifest.json").read_text())
    assert manifest["toolkit"] == "inverse-motor-control"
    assert {p.name for p in (out / "toy").iterdir()} <= set(manifest["files"])
    assert {"squares.parquet", "squares.csv", "report.html"} <= set(manifest["files"])
    # an export inside, itself all listed, belongs to the folder too
    export = out / "toy" / "opensim"
    export.mkdir()
    (export / "a.mot").write_text("x")
    (export / "export.json").write_text(
        json.dumps({"toolkit": "inverse-motor-control", "format": "opensim", "files": ["a.mot"]})
    )
    code = main(["run", "toy.yaml", "--out", str(out), "--quiet", "--overwrite", "--set", "n=5"])
    assert code == 0, capsys.readouterr().err
    assert len(pd.read_parquet(out / "toy" / "squares.parquet")) == 5
    # a folder of an older toolkit: no "toolkit" nor "files", the toolkit in "versions"
    legacy = json.loads((out / "toy" / "manifest.json").read_text())
    del legacy["toolkit"], legacy["files"]
    (out / "toy" / "manifest.json").write_text(json.dumps(legacy))
    (out / "toy" / "notes.txt").write_text("mine")
    code = main(["run", "toy.yaml", "--out", str(out), "--quiet", "--overwrite"])
    assert code == 2 and "'notes.txt'" in _one_error_line(capsys.readouterr().err)
    (out / "toy" / "notes.txt").unlink()
    assert main(["run", "toy.yaml", "--out", str(out), "--quiet", "--overwrite"]) == 0
    assert len(pd.read_parquet(out / "toy" / "squares.parquet")) == 4


def test_a_table_written_twice_is_listed_once(tmp_path, capsys, toy):
    """ocp_solvers rewrote its table after every case, and the manifest listed it once per
    case (issue 23 item 8)."""

    def write_early(config, ctx):
        ctx.write_table("squares", pd.DataFrame({"x": [0]}))

    toy(write_early)
    assert main(["run", "toy.yaml", "--out", str(tmp_path / "out"), "--quiet"]) == 0
    manifest = json.loads((tmp_path / "out" / "toy" / "manifest.json").read_text())
    assert manifest["tables"] == ["squares"]
    assert len(pd.read_parquet(tmp_path / "out" / "toy" / "squares.parquet")) == 4  # the last


def test_exit_codes_tell_the_failure_kinds_apart(tmp_path, capsys, toy):
    assert EXIT_CODES == {
        "ok": 0,
        "internal error": 1,
        "bad input": 2,
        "solve failed": 3,
        "interrupted": 130,
    }
    from ocp.model import ModelError
    from solvers.result import SolveError, SolveResult

    def raises(exc):
        def body(config, ctx):
            raise exc

        return body

    failed = SolveResult(x=None, status="infeasible", success=False, solver="clarabel")
    cases = [
        (None, 0, None),
        (SolveError(failed, "frame 3"), 3, "frame 3: solver 'clarabel' returned status"),
        (ConfigError("n: too many"), 2, "error: n: too many"),
        (ModelError("model: no muscle"), 2, "error: model: no muscle"),
        # a ValueError that is not one of the toolkit's input errors is a bug (issue 23.6)
        (ValueError("matrix: contains NaN"), 1, "internal error (ValueError: matrix: contains"),
        (TypeError("unsupported operand"), 1, "internal error (TypeError: unsupported operand)"),
        (KeyboardInterrupt(), 130, "interrupted: no result folder written"),
    ]
    for exc, code, expected in cases:
        toy(None if exc is None else raises(exc))
        argv = ["run", "toy.yaml", "--out", str(tmp_path / f"out{code}"), "--quiet"]
        assert main(argv) == code, exc
        err = capsys.readouterr().err
        if expected is not None:
            lines = err.strip().splitlines()
            assert len(lines) == 1 and expected in lines[0], err
            assert not (tmp_path / f"out{code}").exists()  # nothing left behind
    assert main(["validate", "toy.yaml", "--set", "n=0"]) == 2
    toy(raises(TypeError("boom")))
    assert main(["run", "toy.yaml", "--out", "o", "--quiet", "--debug"]) == 1
    assert "Traceback" in capsys.readouterr().err


def test_a_numpy_error_mid_run_is_a_bug_not_bad_input(tmp_path, capsys, toy):
    """Issue 23 item 6: every ValueError gave exit 2, "bad input", so a numpy broadcasting
    error mid-run was reported as the user's mistake. Only the toolkit's own input errors
    give 2; this is exit 1 with the one line saying it is a bug."""
    import numpy as np

    def broadcast(config, ctx):
        np.zeros(3) + np.zeros(4)

    toy(broadcast)
    out = tmp_path / "out"
    assert main(["run", "toy.yaml", "--out", str(out), "--quiet"]) == 1
    line = _one_error_line(capsys.readouterr().err)
    assert line.startswith("error: internal error (ValueError: operands could not be broadcast")
    assert "this is a bug; --debug shows the traceback" in line
    assert not out.exists()


@pytest.mark.parametrize(
    "error",
    [
        (errno.ENOSPC, "No space left on device"),
        (errno.EACCES, "Permission denied"),
    ],
)
def test_an_unwritable_result_folder_is_named_not_its_partial(tmp_path, capsys, toy, error):
    """Issue 23 item 6 and issue 26 item 14: a full disk or a refused permission while
    writing the result folder is its own line naming the result folder (never the hidden
    ``.<name>.partial-<pid>`` it is built in) and the file; exit 2, nothing left."""
    number, reason = error

    def refuse(self, path, *args, **kwargs):
        raise OSError(number, reason, str(path))

    toy()
    out = tmp_path / "out"
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(pd.DataFrame, "to_parquet", refuse)
        assert main(["run", "toy.yaml", "--out", str(out), "--quiet"]) == 2
    line = _one_error_line(capsys.readouterr().err)
    assert line == (
        f"error: cannot write squares.parquet in the result folder {out / 'toy'}: {reason}"
    )
    assert not out.exists()


def test_an_os_error_that_is_not_about_the_users_files_is_a_bug(tmp_path, capsys, toy):
    """An OSError on no file of the user's and not the machine's state (no full disk, no
    refused permission) is a bug of the toolkit: exit 1."""

    def missing_internal_file(config, ctx):
        raise FileNotFoundError(errno.ENOENT, "No such file or directory", "/nope/internal.bin")

    toy(missing_internal_file)
    assert main(["run", "toy.yaml", "--out", str(tmp_path / "out"), "--quiet"]) == 1
    assert "this is a bug" in _one_error_line(capsys.readouterr().err)


# ------------------------------------------------------------ list, --help


def test_list_imports_no_solver_stack_and_prints_whole_sentences():
    """``list`` took 10 s (it imported every kind) and cut descriptions mid-sentence."""
    code = (
        "import sys, io, contextlib\n"
        "from experiments.cli import main\n"
        "out = io.StringIO()\n"
        "with contextlib.redirect_stdout(out):\n"
        "    assert main(['list']) == 0\n"
        "heavy = [m for m in ('casadi', 'mujoco', 'cvxpy', 'pandas', 'numpy', 'scipy', "
        "'matplotlib', 'ocp', 'problems', 'solvers') if m in sys.modules]\n"
        "print(repr(heavy))\n"
        "print(out.getvalue())\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"},
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    heavy, listing = done.stdout.split("\n", 1)
    assert heavy == "[]"
    import yaml

    flat = " ".join(listing.split())
    for path in sorted((ROOT / "experiments").glob("*.yaml")):
        data = yaml.safe_load(path.read_text())
        assert f"{path.name} {data['kind']}" in flat
        words = " ".join(data["description"].split())
        end = words.index(". ") + 1 if ". " in words else len(words)  # up to a sentence end
        first = words[:end]
        assert first in flat, (path.name, first)


def test_help_shows_no_rst_markup(capsys):
    for argv in (
        ["--help"],
        *([c, "--help"] for c in ("list", "run", "validate", "compare", "schema", "report")),
    ):
        with pytest.raises(SystemExit) as done:
            main(argv)
        assert done.value.code == 0
        text = capsys.readouterr().out
        assert "`" not in text and ":func:" not in text, argv


def test_main_help_documents_the_exit_codes(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    text = " ".join(capsys.readouterr().out.split())
    for fragment in ("0 success", "1 internal error", "2 bad input", "3 a solve failed", "130"):
        assert fragment in text


# ------------------------------------------------------------ schema


@pytest.mark.parametrize("kind", registry.kind_names())
def test_schema_shows_human_types_without_pydantic_internals(capsys, kind):
    assert main(["schema", kind]) == 0
    out = capsys.readouterr().out
    for internal in (
        "BeforeValidator",
        "Annotated",
        "typing.",
        "<function",
        "<class",
        "Literal[",
        "NoneType",
        "FieldInfo",
        "metadata",
    ):
        assert internal not in out, (kind, internal)
    assert f"kind: one of: {kind} = required" in out
    assert "seed: int in [0, 2147483647] = 0" in out


def test_schema_renders_the_bounds_and_defaults_of_the_kinds(capsys):
    assert main(["schema", "movement_cmes"]) == 0
    out = capsys.readouterr().out
    for line in (
        "solver: one of: auto, native, daqp, bvls, clarabel, osqp = auto",
        "joint_damping_scale: float in [0, 100] = 1.0",
        "exclude_muscles: list of str = []",
        "movements: list of (str or JointAngleFile (fields: file, name, columns, windows,",
        " of at least 1 item = [grasp/neutral]",
        "ocp.max_iter: int in [1, 100000] = 300",
        "ocp.fallback_tol: float in [1e-14, 1] or null = 1.0e-06",
        "weights.torque: finite float in (0, 1e+06] = 1.0",
        "executor.workers: int in [1, 256] = 1",
    ):
        assert line in out, line
    assert main(["schema", "static_postures"]) == 0
    assert "level_fraction: float in [0, 1] = 0.9" in capsys.readouterr().out


def test_human_type_renders_any_pydantic_bounds():
    """Bounds come from the fields' metadata, so any Field(ge=..., lt=...) shows."""

    class Inner(BaseModel):
        a: int = 1

    class Model(BaseModel):
        ratio: float = Field(0.5, gt=0, lt=1)
        count: int = Field(3, ge=2)
        top: float = Field(1.0, le=5)
        level: Annotated[float, Field(ge=0, le=10, allow_inf_nan=False)] = 1.0
        names: list[str] = Field(default_factory=list, min_length=2, max_length=5)
        positive: list[Annotated[int, Field(gt=0)]] = Field(default_factory=lambda: [1])
        choice: Literal["x", "y"] | None = None
        table: dict[str, list[float]] = Field(default_factory=dict)
        label: str = Field("t", max_length=8)
        inner: Inner = Inner()

    fields = Model.model_fields
    assert human_type(fields["ratio"].annotation, fields["ratio"].metadata) == "float in (0, 1)"
    assert human_type(fields["count"].annotation, fields["count"].metadata) == "int >= 2"
    assert human_type(fields["top"].annotation, fields["top"].metadata) == "float <= 5"
    level = human_type(fields["level"].annotation, fields["level"].metadata)
    assert level == "finite float in [0, 10]"
    names = human_type(fields["names"].annotation, fields["names"].metadata)
    assert names == "list of str of at least 2 and at most 5 items"
    assert human_type(fields["positive"].annotation) == "list of (int > 0)"
    assert human_type(fields["choice"].annotation) == "one of: x, y or null"
    assert human_type(fields["table"].annotation) == "mapping of str to list of float"
    label = human_type(fields["label"].annotation, fields["label"].metadata)
    assert label == "str of at most 8 characters"
    lines = describe(Model)
    assert "inner.a: int = 1" in lines and "choice: one of: x, y or null = null" in lines


# ------------------------------------------------------------ compare


def _folder(path: Path, **tables: pd.DataFrame) -> Path:
    path.mkdir()
    (path / "manifest.json").write_text("{}")  # a result folder (compare_folders)
    (path / "config.yaml").write_text("name: x\n")
    for name, frame in tables.items():
        frame.to_parquet(path / f"{name}.parquet")
    return path


def test_compare_prints_integer_row_counts_and_what_differs(tmp_path, capsys):
    base = pd.DataFrame({"dof": ["a", "b", "c"], "k": [1.0, 2.0, 3.0], "n": [1, 2, 3]})
    x = _folder(tmp_path / "x", t=base, rows=base, gone=base)
    y = _folder(
        tmp_path / "y",
        t=base.assign(k=[1.0, 2.5, 3.0], dof=["a", "b", "z"], n=[1.0, 2.0, 3.0]),
        rows=base.iloc[:2],
    )
    assert main(["compare", str(x), str(y)]) == 1
    out = capsys.readouterr().out
    assert ".0 " not in out.split("differing columns:")[0]  # 3 rows, not 3.0
    lines = {line.split()[0] + " " + line.split()[1]: line for line in out.splitlines()[1:] if line}
    assert lines["gone only_first"].split()[2:4] == ["3", "-"]
    assert lines["rows differs"].split()[2:4] == ["3", "2"]
    detail = out.split("differing columns:")[1]
    assert "row 1: 2.0 vs 2.5" in detail and "0.5" in detail  # values and size
    assert "row 2: 'c' vs 'z'" in detail
    assert "dtype int64 vs float64" in detail
    assert "3 rows vs 2" in detail


def test_compare_names_a_column_in_one_folder_only(tmp_path):
    from experiments.reporting.compare import compare_folders

    a = pd.DataFrame({"k": [1, 2]})
    result = compare_folders(
        _folder(tmp_path / "x", t=a), _folder(tmp_path / "y", t=a.assign(extra=[0, 0]))
    )
    (row,) = result.columns.to_dict("records")
    assert (row["column"], row["detail"], row["differing_rows"]) == (
        "extra",
        "only in the second",
        -1,
    )
    assert result.columns.differing_rows.dtype.kind == "i"
    assert result.columns.first_row.dtype.kind == "i"
    assert result.tables.rows_first.dtype.kind == "i"


def test_compare_of_two_real_identical_result_folders_is_quiet(tmp_path, capsys, toy):
    assert main(["run", "toy.yaml", "--out", str(tmp_path / "a"), "--quiet"]) == 0
    assert main(["run", "toy.yaml", "--out", str(tmp_path / "b"), "--quiet"]) == 0
    capsys.readouterr()
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert main(["compare", str(tmp_path / "a" / "toy"), str(tmp_path / "b" / "toy")]) == 0
    captured = capsys.readouterr()
    assert "identical" in captured.out and not captured.err
    manifest = json.loads((tmp_path / "a" / "toy" / "manifest.json").read_text())
    assert manifest["tables"] == ["squares"]


# ------------------------------------------------------------ model


def test_dof_index_and_muscle_index_take_one_name_or_a_list(model):
    from ocp.model import ModelError

    j = model.dof_index("flexion_r")
    assert isinstance(j, int) and model.dof_names[j] == "flexion_r"
    both = model.dof_index(["flexion_r", "pro_sup_r"])
    assert list(both) == [model.dof_names.index("flexion_r"), model.dof_names.index("pro_sup_r")]
    assert model.dof_index(("flexion_r",)).tolist() == [j]
    with pytest.raises(ModelError, match="unknown dof 'f'"):  # never the first character
        model.dof_index("f")
    m = model.muscle_index("FDS2_r")
    assert isinstance(m, int) and model.muscle_names[m] == "FDS2_r"
    with pytest.raises(ModelError, match="unknown muscle 'FDS2'"):
        model.muscle_index("FDS2")


def test_checking_names_the_field_and_keeps_what_the_message_says():
    from experiments.core.config import FieldError, checking
    from ocp.errors import InputError

    cases = {
        ("controlled_dofs", "dof: unknown dof 'w'"): "field 'controlled_dofs': unknown dof 'w'",
        ("levels", "levels.mcp2: 0..3 is out"): "field 'levels.mcp2': 0..3 is out",
        ("muscles", "muscles: unknown muscle 'Z'"): "field 'muscles': unknown muscle 'Z'",
        ("x", "FDS2_r: too weak"): "field 'x': FDS2_r: too weak",  # a name is kept
        ("x", "/a/b.csv: no rows"): "field 'x': /a/b.csv: no rows",
        ("x", "first line\nsecond"): "field 'x': first line",
    }
    for (field, message), expected in cases.items():
        with pytest.raises(FieldError) as caught, checking(field):
            raise InputError(message)
        assert str(caught.value) == expected
    # a ValueError that is not an input error is a bug of the check: it is not renamed
    with pytest.raises(ValueError) as caught, checking("x"):
        raise ValueError("operands could not be broadcast together")
    assert type(caught.value) is ValueError
    with pytest.raises(FieldError, match=r"field 'f': cannot read /nope \(No such file"):
        with checking("f"):
            Path("/nope").read_text()
    with checking("f"):  # nothing raised, nothing changed
        pass
    with pytest.raises(TypeError), checking("f"):  # not about the input: a bug, unchanged
        raise TypeError("bug")


def test_a_corrupt_table_in_a_users_folder_is_bad_input(tmp_path, capsys, toy):
    """Under the exit codes of issue 23 item 6 a truncated Parquet file of the user's result
    folder (pyarrow's ArrowInvalid, a ValueError) must stay bad input naming the file, for
    ``compare`` as for ``report``."""
    for out in ("a", "b"):
        assert main(["run", "toy.yaml", "--out", str(tmp_path / out), "--quiet"]) == 0
    capsys.readouterr()
    table = tmp_path / "b" / "toy" / "squares.parquet"
    table.write_bytes(table.read_bytes()[:40])
    code = main(["compare", str(tmp_path / "a" / "toy"), str(tmp_path / "b" / "toy")])
    line = _one_error_line(capsys.readouterr().err)
    assert code == 2, line
    assert line.startswith(f"error: {table}: not a readable Parquet table ("), line


def test_an_experiment_file_that_is_a_fifo_is_named_as_such(tmp_path, capsys, monkeypatch):
    """Issue 26 item 10: a FIFO was reported as "no such file and no bundled experiment"."""
    import os

    monkeypatch.chdir(tmp_path)
    os.mkfifo(tmp_path / "pipe.yaml")
    assert main(["validate", "pipe.yaml"]) == 2
    line = _one_error_line(capsys.readouterr().err)
    assert line == "error: pipe.yaml: not a regular file; allowed: an experiment YAML file"


@pytest.mark.parametrize(
    ("override", "field", "allowed"),
    [
        ("movements=[{file: a.mot, bogus: 1}]", "movements.0.file.bogus", "file, name, columns"),
        ("ocp={bogus: 1}", "ocp.bogus", "formulation, drift_weight"),
        ("executor={bogus: 1}", "executor.bogus", "kind, workers"),
    ],
)
def test_an_unknown_field_of_an_entry_lists_the_allowed_ones(
    tmp_path, capsys, override, field, allowed
):
    """Issue 26 item 14: an unknown key in a ``movements`` file entry (a list item of a
    tagged union) gave an empty "allowed:" list."""
    (tmp_path / "g.yaml").write_text(GRASP)
    assert main(["validate", "g.yaml", "--set", override]) == 2
    line = _one_error_line(capsys.readouterr().err)
    assert f"unknown field '{field}'; allowed: {allowed}" in line, line
