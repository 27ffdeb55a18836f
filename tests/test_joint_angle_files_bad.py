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
