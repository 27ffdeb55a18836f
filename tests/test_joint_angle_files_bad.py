"""Bad joint-angle files: ``experiments run`` exits 2 with one line naming the file and
the line or column, and writes nothing; the library raises the same ``JointAngleError``.
Out-of-range values are an error by default and clipped with a warning on request."""

import warnings

import numpy as np
import pytest

from experiments.cli import main
from ocp.movements.joint_angles import JointAngleError, JointAngleWarning, read_joint_angles

HEADER = "trial\nversion=1\nnRows={rows}\nnColumns=2\ninDegrees=yes\nendheader\n"


def _mot(rows, columns="time\tflexion_r", header=HEADER):
    body = "".join(f"{t}\t{v}\n" for t, v in rows)
    return header.format(rows=len(rows)) + columns + "\n" + body


GOOD = [(k / 10, 5.0 * k) for k in range(8)]  # flexion_r 0 to 35 deg in 0.7 s
BAD = {
    "unknown column": (_mot(GOOD, "time\twrist"), "column 'wrist': unknown column"),
    "NaN": (_mot([*GOOD[:3], (0.3, "nan"), *GOOD[4:]]), "line 11, column 'flexion_r': nan"),
    "bad number": (_mot([*GOOD[:3], (0.3, "1,5"), *GOOD[4:]]), "line 11, column 'flexion_r'"),
    "time goes back": (
        _mot([*GOOD[:4], (0.25, 40.0), *GOOD[5:]]),
        "line 12: time 0.25 is not after 0.3",
    ),
    "too few frames": (_mot(GOOD[:3]), "3 frames; at least 5"),
    "out of range": (_mot([*GOOD[:5], (0.5, 200.0), *GOOD[6:]]), "line 13, column 'flexion_r'"),
    "no endheader": (_mot(GOOD).replace("endheader\n", ""), "no 'endheader' line"),
    "no inDegrees": (_mot(GOOD).replace("inDegrees=yes\n", ""), "no inDegrees line"),
    "bad inDegrees": (_mot(GOOD).replace("=yes", "=maybe"), "line 5: inDegrees='maybe'"),
    "nRows wrong": (_mot(GOOD).replace("nRows=8", "nRows=9"), "line 3: the header says nRows=9"),
    "first column": (_mot(GOOD, "t\tflexion_r"), "the first column is 't'; expected 'time'"),
    "cells": (_mot(GOOD).replace("0.2\t10.0", "0.2\t10.0\t3"), "line 10: 3 cells, expected 2"),
    # issue 26 item 14: the last of two contradictory header lines silently won
    "contradictory inDegrees": (
        _mot(GOOD).replace("inDegrees=yes\n", "inDegrees=yes\ninDegrees=no\n"),
        "line 6: inDegrees=no contradicts inDegrees=yes at line 5",
    ),
    "contradictory nRows": (
        _mot(GOOD).replace("nRows=8\n", "nRows=8\nnRows=80\n"),
        "line 4: nRows=80 contradicts line 3 (nRows=8)",
    ),
}


def _run(tmp_path, capsys, text, entry="trial.mot", raw=None):
    (tmp_path / "trial.mot").write_bytes(raw if raw is not None else text.encode())
    (tmp_path / "exp.yaml").write_text(
        f"name: x\nkind: movement_cmes\nmovements: [{entry}]\nstiffness: [1]\ndiagnostics: false\n"
    )
    code = main(["run", str(tmp_path / "exp.yaml"), "--out", str(tmp_path / "out"), "--quiet"])
    return code, capsys.readouterr().err.strip().splitlines()


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_file_is_one_line_exit_2_nothing_written(tmp_path, capsys, model, case):
    text, message = BAD[case]
    code, lines = _run(tmp_path, capsys, text)
    assert code == 2 and len(lines) == 1, lines
    assert "trial.mot" in lines[0] and message in lines[0], lines[0]
    assert not (tmp_path / "out").exists()
    with pytest.raises(JointAngleError, match="trial.mot"):
        read_joint_angles(tmp_path / "trial.mot", model)


def test_non_utf8_file_names_the_line(tmp_path, capsys):
    raw = _mot(GOOD).encode().replace(b"0.3\t15.0", b"0.3\t15.0\xff")
    code, lines = _run(tmp_path, capsys, "", raw=raw)
    assert code == 2 and len(lines) == 1, lines
    assert "trial.mot: line 11: byte 0xff is not UTF-8 text" in lines[0]
    assert not (tmp_path / "out").exists()


def test_window_outside_the_file_and_unknown_mapping(tmp_path, capsys):
    entry = "{file: trial.mot, windows: {flex: [0, 2]}}"
    code, lines = _run(tmp_path, capsys, _mot(GOOD), entry)
    assert code == 2 and len(lines) == 1
    assert (
        "trial.mot: windows: flex: [0, 2] s is outside the file's time span [0, 0.7] s" in lines[0]
    )
    entry = "{file: trial.mot, columns: {flexion_r: wrist}}"
    code, lines = _run(tmp_path, capsys, _mot(GOOD), entry)
    assert code == 2 and "columns: 'flexion_r': maps to 'wrist', not a DOF" in lines[0]
    code, lines = _run(tmp_path, capsys, _mot(GOOD), "{file: trial.mot, out_of_range: wrap}")
    assert code == 2 and len(lines) == 1 and "out_of_range" in lines[0], lines
    assert not (tmp_path / "out").exists()


def test_clip_warns_once_per_column_and_clips(tmp_path, model):
    path = tmp_path / "trial.mot"
    path.write_text(_mot([*GOOD[:5], (0.5, 200.0), (0.6, 210.0), GOOD[7]]))
    with pytest.warns(JointAngleWarning, match="column 'flexion_r': 2 of 8 values") as caught:
        angles = read_joint_angles(path, model, out_of_range="clip")
    assert len(caught) == 1 and "first at line 13" in str(caught[0].message)
    hi = model.dof_range[model.dof_names.index("flexion_r"), 1]
    assert angles.clipped == {"flexion_r": 2}
    np.testing.assert_allclose(angles.values[5:7, 0], hi)
    path.write_text(_mot(GOOD))  # inside the range: no warning, nothing clipped
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert read_joint_angles(path, model, out_of_range="clip").clipped == {}


def _validate(tmp_path, capsys, entry: str) -> tuple[int, list[str]]:
    (tmp_path / "exp.yaml").write_text(
        f"name: x\nkind: movement_cmes\nmovements: [{entry}]\nstiffness: [1]\ndiagnostics: false\n"
    )
    code = main(["validate", str(tmp_path / "exp.yaml")])
    return code, capsys.readouterr().err.strip().splitlines()


def test_a_fifo_is_refused_not_waited_on(tmp_path, capsys, monkeypatch):
    """Issue 26 item 10: a FIFO as a movement file hung validate forever (reading it waits
    for a writer). A non-regular file is refused at once, by its kind; so is a folder."""
    import os

    monkeypatch.chdir(tmp_path)
    os.mkfifo(tmp_path / "pipe.mot")
    (tmp_path / "folder.mot").mkdir()
    for name, kind in (("pipe.mot", "a FIFO (named pipe)"), ("folder.mot", "a folder")):
        code, lines = _validate(tmp_path, capsys, name)
        assert code == 2 and len(lines) == 1, lines
        assert f"field 'movements': {name}: {kind}, not a regular file" in lines[0], lines[0]
    with pytest.raises(JointAngleError, match="not a regular file"):
        read_joint_angles(tmp_path / "pipe.mot", None)


def test_the_frame_count_is_checked_before_anything_is_allocated(tmp_path, capsys, monkeypatch):
    """Issue 26 item 9: six rows spanning 0 to 1e6 s were accepted as 1e8 frames (17 GiB
    on myohand_r); times near 1e306 gave an OverflowError. The frame count and its memory
    are checked first, against max_frames (default 100,000), which the entry can raise."""
    monkeypatch.chdir(tmp_path)
    for name, end in (("long.mot", 1e6), ("huge.mot", 1e306)):
        # flexion_r moves in the first 200 s (the window below) and slowly after
        rows = [(0.0, 0.0), (100.0, 40.0)] + [(end * k / 5, 5.0 * k) for k in range(1, 6)]
        (tmp_path / name).write_text(_mot(rows))
    code, lines = _validate(tmp_path, capsys, "long.mot")
    assert code == 2 and len(lines) == 1, lines
    assert "long.mot: time: 1e+06 s at 100 frames/s is 1e+08 frames (" in lines[0]
    assert "GiB for q, qdot and qddot of 23 DOFs alone); allowed: at most max_frames" in lines[0]
    code, lines = _validate(tmp_path, capsys, "huge.mot")
    assert code == 2 and len(lines) == 1, lines
    assert "huge.mot: time: 1e+306 s at 100 frames/s is 1e+308 frames" in lines[0]
    # raised in the entry: a window of 20,001 frames passes with max_frames 20001 only
    window = "{file: long.mot, windows: {a: [0, 200]}"
    code, lines = _validate(tmp_path, capsys, window + "}")
    assert code == 0, lines
    code, lines = _validate(tmp_path, capsys, window + ", max_frames: 20000}")
    assert code == 2 and "is 2e+04 frames" in lines[0] and "max_frames = 20000" in lines[0]
    code, lines = _validate(tmp_path, capsys, "{file: long.mot, max_frames: 100000000}")
    assert code == 2 and "max_frames': Input should be less than or equal to 10000000" in lines[0]


def test_a_csv_cell_over_the_field_limit_is_bad_input(tmp_path, capsys, monkeypatch):
    """Issue 26 item 11: a CSV cell over 131,072 characters gave "_csv.Error" (exit 1)."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "big.csv").write_text("time,flexion_r\n0," + "1" * 140_000 + "\n")
    code, lines = _validate(tmp_path, capsys, "big.csv")
    assert code == 2 and len(lines) == 1, lines
    assert "big.csv: line 2: not valid CSV (field larger than field limit (131072))" in lines[0]


def test_a_path_that_is_not_a_joint_angle_file_is_named_whole(tmp_path, capsys):
    """Issue 26 item 14: ``f/elbow.txt`` was reported as the unknown movement 'f'."""
    for entry, what in (
        ("f/elbow.txt", "'f/elbow.txt': the file type '.txt' is not a joint-angle file"),
        ("a/b/c", "'a/b/c': a path without a file type is not a joint-angle file"),
    ):
        code, lines = _validate(tmp_path, capsys, entry)
        assert code == 2 and len(lines) == 1, lines
        assert f"field 'movements': {what}; allowed: a .mot, .sto or .csv file" in lines[0]


def test_a_cutoff_whose_smoothing_weight_overflows_is_rejected_by_name(tmp_path, capsys):
    """Issue 26 item 13: ``cutoff_hz: 1.0e-300``, which the schema allowed, gave scipy's
    "array must not contain infs or NaNs". The bound is 0.01 Hz; the library names the
    cut-off when its smoothing weight is not finite."""
    from ocp.errors import InputError
    from ocp.movements.joint_angles import smoothing_lambda

    (tmp_path / "trial.mot").write_text(_mot(GOOD))
    entry = f"{{file: {tmp_path / 'trial.mot'}, cutoff_hz: 1.0e-300}}"
    code, lines = _validate(tmp_path, capsys, entry)
    assert code == 2 and len(lines) == 1, lines
    assert (
        "field 'movements.0.file.cutoff_hz': Input should be greater than or equal to 0.01"
        in (lines[0])
    )
    with pytest.raises(InputError, match="cutoff_hz: 1e-300 Hz .* gives the smoothing weight inf"):
        smoothing_lambda(1e-300, 0.01)
