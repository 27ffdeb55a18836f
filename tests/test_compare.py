"""``experiments compare``: which table, column and rows differ, and by how much."""

from __future__ import annotations

import warnings

import numpy as np
import pandas as pd

from experiments.cli import main
from experiments.reporting.compare import TIMING, compare_folders


def _folder(path, **tables):
    path.mkdir()
    (path / "manifest.json").write_text("{}")  # a result folder (compare_folders)
    (path / "config.yaml").write_text("name: x\n")
    for name, frame in tables.items():
        frame.to_parquet(path / f"{name}.parquet")
    return path


def test_a_differing_column_is_named_with_its_rows_and_size(tmp_path):
    base = pd.DataFrame({"dof": ["a", "b", "c"], "error": [1.0, np.nan, 3.0], "n": [1, 2, 3]})
    changed = base.assign(error=[1.0, np.nan, 3.25])
    result = compare_folders(
        _folder(tmp_path / "x", t=base, u=base), _folder(tmp_path / "y", t=changed, u=base)
    )
    assert not result.identical
    status = dict(zip(result.tables.table, result.tables.status, strict=True))
    assert status == {"t": "differs", "u": "identical"}
    (row,) = result.columns.to_dict("records")
    assert (row["table"], row["column"], row["differing_rows"], row["first_row"]) == (
        "t",
        "error",
        1,
        2,
    )
    assert row["max_abs_diff"] == 0.25


def test_column_patterns_leave_wall_times_out(tmp_path):
    a = pd.DataFrame({"iterations": [3, 4], "solve_seconds": [0.1, 0.2]})
    b = a.assign(solve_seconds=[0.3, 0.1])
    x, y = _folder(tmp_path / "x", solves=a), _folder(tmp_path / "y", solves=b)
    assert not compare_folders(x, y).identical
    assert compare_folders(x, y, ["*.solve_seconds"]).identical
    assert compare_folders(x, y, TIMING).identical
    assert not compare_folders(x, y.parent / "y", ["solves.iterations"]).identical
    # a changed non-timing column is still caught under the timing preset
    z = _folder(tmp_path / "z", solves=b.assign(iterations=[3, 5]))
    assert not compare_folders(x, z, TIMING).identical


def test_a_missing_table_or_column_and_a_dtype_change_differ(tmp_path):
    a = pd.DataFrame({"k": [1, 2]})
    x = _folder(tmp_path / "x", t=a, only_here=a)
    y = _folder(tmp_path / "y", t=a.assign(extra=[0, 0]))
    result = compare_folders(x, y)
    status = dict(zip(result.tables.table, result.tables.status, strict=True))
    assert status == {"only_here": "only_first", "t": "differs"}
    z = _folder(tmp_path / "z", t=a.astype(float), only_here=a)
    assert not compare_folders(x, z).identical


def test_identical_folders_warn_nothing_and_exit_0(tmp_path, capsys):
    a = pd.DataFrame({"x": [np.nan, np.nan]})
    x, y = _folder(tmp_path / "x", t=a), _folder(tmp_path / "y", t=a)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert main(["compare", str(x), str(y)]) == 0
    out = capsys.readouterr().out
    assert "identical" in out and "differing columns" not in out


def test_cli_prints_the_differing_columns_and_honours_ignore_timing(tmp_path, capsys):
    a = pd.DataFrame({"wall_seconds": [1.0], "objective": [2.0]})
    x = _folder(tmp_path / "x", ocp_stats=a)
    y = _folder(tmp_path / "y", ocp_stats=a.assign(wall_seconds=[9.0]))
    assert main(["compare", str(x), str(y)]) == 1
    out = capsys.readouterr().out
    assert "differing columns" in out and "wall_seconds" in out
    assert main(["compare", str(x), str(y), "--ignore-timing"]) == 0


def test_folders_that_are_not_result_folders_are_bad_input(tmp_path, capsys):
    """Issue 26 item 14: two folders of anything else were "identical" (exit 0) with a raw
    "Empty DataFrame" printed. Now each must be a result folder (``manifest.json`` and
    ``config.yaml``, as ``report`` requires) with a table: exit 2, one line."""
    for name in ("a", "b"):
        (tmp_path / name).mkdir()
        (tmp_path / name / "notes.txt").write_text("not a result\n")
    assert main(["compare", str(tmp_path / "a"), str(tmp_path / "b")]) == 2
    out, err = capsys.readouterr()
    assert "Empty DataFrame" not in out and "identical" not in out
    assert err.strip().count("\n") == 0 and "a: not a result folder (needs manifest.json" in err
    for name in ("a", "b"):  # result folders without a table
        (tmp_path / name / "manifest.json").write_text("{}")
        (tmp_path / name / "config.yaml").write_text("name: x\n")
    assert main(["compare", str(tmp_path / "a"), str(tmp_path / "b")]) == 2
    out, err = capsys.readouterr()
    assert "Empty DataFrame" not in out and "no table (*.parquet) in either folder" in err


def test_ignore_timing_follows_what_each_folder_declares(tmp_path):
    """Issue 23 item 3: timing is what the table declared where it was written (the
    manifest's ``timing``), not what its name looks like; a folder from before the
    declaration falls back to the name patterns."""
    import json

    from experiments.reporting.compare import TIMING, declared_timing

    new, old = tmp_path / "new", tmp_path / "old"
    for folder in (new, old):
        folder.mkdir()
    manifest = {"tables": ["t", "w"], "timing": {"w": ["*"], "t": ["load", "odd*name"]}}
    (new / "manifest.json").write_text(json.dumps(manifest))
    (old / "manifest.json").write_text(json.dumps({"tables": ["t"]}))
    assert sorted(declared_timing(new)) == ["t.load", "t.odd[*]name", "w"]
    assert declared_timing(old) == TIMING
    # a column named like a wall time but not declared stays compared
    import fnmatch

    assert not any(fnmatch.fnmatchcase("t.solve_seconds", p) for p in declared_timing(new))
    assert fnmatch.fnmatchcase("t.odd*name", "t.odd[*]name")
