"""The one cache (ocp/native/cache.py): location, the key rule, size per kind, clearing;
``experiments cache info|clear``; sweep chunks removed once the result folder is written
unless kept, and kept (and resumed) when the run did not finish."""

from __future__ import annotations

import hashlib
import json
import os
import subprocess

import pandas as pd
import pytest

from experiments.cli import main
from experiments.core.experiment_files import load_config
from experiments.core.runner import run_experiment
from experiments.kinds.static_postures import run as static_postures
from experiments.sweep.chunk_store import ChunkStore, TableSetStore
from ocp.native.cache import (
    CACHE_KINDS,
    KEY_LENGTH,
    cache_key,
    cache_root,
    cache_usage,
    clear_cache,
)
from ocp.native.fingerprint import code_fingerprint


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    return tmp_path / "xdg" / "inverse-motor-control"


def test_root_follows_xdg_cache_home_else_home(cache, monkeypatch, tmp_path):
    assert cache_root() == cache and cache_root("native") == cache / "native"
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert cache_root("datasets") == tmp_path / "home/.cache/inverse-motor-control/datasets"
    assert cache_root("a_new_kind") == tmp_path / "home/.cache/inverse-motor-control/a_new_kind"
    for bad in ("../x", "", ".", "Native", "a/b"):
        with pytest.raises(ValueError, match="not a cache kind name"):
            cache_root(bad)


def test_key_is_sha256_of_inputs_and_code():
    inputs = {"b": [1, 2.5], "a": "x"}
    payload = json.dumps(inputs, sort_keys=True).encode() + b"\0"
    payload += code_fingerprint("ocp.native.cache").encode()
    expected = hashlib.sha256(payload).hexdigest()[:KEY_LENGTH]  # independent recomputation
    assert cache_key(inputs, code=("ocp.native.cache",)) == expected
    assert cache_key({"a": "x", "b": [1, 2.5]}, code=("ocp.native.cache",)) == expected
    assert cache_key(inputs) != expected  # the code is part of the key
    assert cache_key(inputs, code=("ocp.native.blas",)) != expected
    assert cache_key({"b": [1, 2.5], "a": "y"}, code=("ocp.native.cache",)) != expected
    with pytest.raises(TypeError):
        cache_key({"a": object()})


def _fill(cache):
    (cache / "native").mkdir(parents=True)
    (cache / "native" / "lib_a.so").write_bytes(b"x" * 1000)
    (cache / "native" / "lib_b.so").write_bytes(b"x" * 24)
    sweep = cache / "static_postures" / "0123abcd"
    sweep.mkdir(parents=True)
    for n in range(3):
        (sweep / f"chunk_{n:06d}.parquet").write_bytes(b"y" * 4096)


def test_usage_counts_entries_and_bytes(cache):
    _fill(cache)
    usage = {u.kind: u for u in cache_usage()}
    assert list(usage) == list(CACHE_KINDS)
    assert (usage["native"].entries, usage["native"].bytes) == (2, 1024)
    assert (usage["static_postures"].entries, usage["static_postures"].bytes) == (1, 3 * 4096)
    assert usage["datasets"].entries == 0 and usage["datasets"].bytes == 0
    du = subprocess.run(  # independent: GNU du's apparent size in bytes
        ["du", "-sb", str(cache / "static_postures")], capture_output=True, text=True
    )
    if du.returncode == 0:
        folder_itself = os.lstat(cache / "static_postures").st_size
        folder_itself += os.lstat(cache / "static_postures" / "0123abcd").st_size
        assert int(du.stdout.split()[0]) - folder_itself == usage["static_postures"].bytes


def test_clear_removes_only_the_named_kinds_and_never_follows_links(cache, tmp_path):
    _fill(cache)
    outside = tmp_path / "mine"
    outside.mkdir()
    (outside / "keep.txt").write_text("not the cache's")
    (cache / "datasets").symlink_to(outside, target_is_directory=True)
    with pytest.raises(ValueError, match="allowed: native, datasets"):
        clear_cache(["native", "bogus"])
    assert (cache / "native" / "lib_a.so").is_file()  # nothing removed on bad input
    removed = clear_cache(["native", "datasets"])
    assert [(u.kind, u.entries) for u in removed] == [("native", 2), ("datasets", 1)]
    assert not (cache / "native").exists() and not (cache / "datasets").exists()
    assert (outside / "keep.txt").is_file()
    assert (cache / "static_postures" / "0123abcd").is_dir()
    clear_cache()
    assert all(u.entries == 0 for u in cache_usage())


def test_a_kind_folder_of_another_module_is_measured_and_cleared(cache, capsys):
    (cache / "other_kind").mkdir(parents=True)
    (cache / "other_kind" / "q.npz").write_bytes(b"z" * 10)
    assert cache_usage()[-1] == cache_usage(["other_kind"])[0]
    assert (cache_usage()[-1].kind, cache_usage()[-1].bytes) == ("other_kind", 10)
    assert main(["cache", "info"]) == 0
    assert "other_kind              1       10 B  not a documented kind" in capsys.readouterr().out
    assert main(["cache", "clear", "--kind", "other_kind"]) == 0
    assert not (cache / "other_kind").exists()


def test_cli_cache_info_and_clear(cache, capsys):
    _fill(cache)
    assert main(["cache", "info"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0] == f"cache: {cache}"
    rows = {line.split()[0]: line.split() for line in out[2:]}
    assert set(rows) == {*CACHE_KINDS, "total"}
    assert rows["native"][1:3] == ["2", "1.0"] and rows["native"][3] == "KB"
    assert rows["total"][1] == "3"
    assert main(["cache", "clear", "--kind", "native", "--kind", "movement_cmes"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 2 and lines[0].startswith("removed native: 2 entries, 1.0 KB")
    assert lines[1].startswith("removed movement_cmes: 0 entries")
    assert not (cache / "native").exists() and (cache / "static_postures").is_dir()


def test_a_stray_folder_in_the_cache_is_no_kind_and_is_left_alone(cache, capsys):
    """Issue 26 item 14: one folder of another name in the cache (``My-Stuff``) made
    ``cache info`` and ``cache clear`` exit 2, so the cache could not be cleared."""
    _fill(cache)
    (cache / "My-Stuff").mkdir()
    (cache / "My-Stuff" / "notes.txt").write_text("mine")
    assert main(["cache", "info"]) == 0
    out = capsys.readouterr().out
    assert f"not a cache kind: {cache / 'My-Stuff'} (left in place by cache clear)" in out
    assert "My-Stuff " not in out.split("total")[0]  # not a row of the kinds
    assert main(["cache", "clear"]) == 0
    out = capsys.readouterr().out
    assert "removed native: 2 entries" in out and f"left {cache / 'My-Stuff'}" in out
    assert not (cache / "native").exists()
    assert (cache / "My-Stuff" / "notes.txt").read_text() == "mine"


@pytest.mark.parametrize("action", ["info", "clear"])
def test_a_cache_folder_that_is_a_file_is_one_line_exit_2(cache, capsys, action):
    """Issue 26 item 14: with a file where the cache folder goes, ``cache clear`` printed
    "removed ..." for every kind."""
    cache.parent.mkdir(parents=True)
    cache.write_text("a file, not the cache")
    assert main(["cache", action]) == 2
    out, err = capsys.readouterr()
    assert "removed" not in out
    lines = err.strip().splitlines()
    assert len(lines) == 1 and f"cache: {cache} is not a folder" in lines[0], err
    assert cache.read_text() == "a file, not the cache"


def test_cli_cache_clear_unknown_kind_is_one_line_exit_2(cache, capsys):
    _fill(cache)
    assert main(["cache", "clear", "--kind", "chunks"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "'chunks'" in err[0]
    assert all(kind in err[0] for kind in CACHE_KINDS)
    assert (cache / "native" / "lib_a.so").is_file()


def test_store_remove_takes_only_its_own_chunks(tmp_path):
    store = ChunkStore(tmp_path / "chunks", "fp")
    for n in range(2):
        store.write(n, pd.DataFrame({"x": [n]}))
    (tmp_path / "chunks" / "notes.txt").write_text("the user's")
    removed = store.remove()
    assert sorted(p.name for p in removed) == [
        "chunk_000000.parquet",
        "chunk_000000.sha256",
        "chunk_000001.parquet",
        "chunk_000001.sha256",
    ]
    assert [p.name for p in (tmp_path / "chunks").iterdir()] == ["notes.txt"]
    cases = TableSetStore(tmp_path / "cases", "fp")
    cases.write(0, {"a": pd.DataFrame({"x": [1]}), "b": pd.DataFrame({"y": [2]})})
    assert [p.name for p in cases.remove()] == ["chunk_000000"]
    assert not (tmp_path / "cases").exists()  # empty, so removed too


def _tiny(tmp_path, polynomial_file, extra=""):
    path = tmp_path / "tiny.yaml"
    path.write_text(
        "name: tiny\nkind: static_postures\nn_postures: 40\nchunk_size: 20\n"
        "stiffness_levels: [1]\nreference_postures: 0\nderivative_postures: 5\n"
        f"figure_sample: 100\nexecutor: {{workers: 1}}\npolynomial_file: {polynomial_file}\n"
        + extra
    )
    return path


@pytest.mark.slow  # end to end; moved out of the default run (< 4 min on 2 cores)
def test_finished_chunks_are_removed_unless_kept(cache, tmp_path, polynomial_file, capsys):
    path = _tiny(tmp_path, polynomial_file)
    code = main(["run", str(path), "--out", str(tmp_path / "out"), "--quiet", "--keep-chunks"])
    assert code == 0, capsys.readouterr().err
    folder = tmp_path / "out" / "tiny"
    sweep = json.loads((folder / "manifest.json").read_text())["sweep"]
    assert sweep["chunks_computed"] == 2 and sweep["chunks_kept"] is True
    assert sweep["chunk_dir"].startswith(str(cache / "static_postures"))
    assert len([p for p in os.listdir(sweep["chunk_dir"]) if p.endswith(".parquet")]) == 2
    assert cache_usage(["static_postures"])[0].entries == 1
    run_experiment(str(path), tmp_path / "out", quiet=True, overwrite=True)  # not kept now
    sweep = json.loads((folder / "manifest.json").read_text())["sweep"]
    assert sweep["chunks_reused"] == 2 and sweep["chunks_kept"] is False
    assert not os.path.exists(sweep["chunk_dir"])
    assert cache_usage(["static_postures"])[0].entries == 0
    kept = _tiny(tmp_path, polynomial_file, "keep_chunks: true\n")  # the config field
    assert load_config(kept).keep_chunks and "keep_chunks" in static_postures.Config.model_fields


@pytest.mark.slow  # end to end; moved out of the default run (< 4 min on 2 cores)
def test_interrupted_run_keeps_its_chunks_and_resumes(
    cache, tmp_path, polynomial_file, monkeypatch
):
    path = _tiny(tmp_path, polynomial_file)

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    with monkeypatch.context() as patch:
        patch.setattr(static_postures, "report", interrupted)  # after the sweep
        with pytest.raises(KeyboardInterrupt):
            run_experiment(str(path), tmp_path / "out", quiet=True)
    assert not (tmp_path / "out" / "tiny").exists()
    (chunks,) = (cache / "static_postures").iterdir()
    assert len(list(chunks.glob("chunk_*.parquet"))) == 2
    folder = run_experiment(str(path), tmp_path / "out", quiet=True, resume=True)
    sweep = json.loads((folder / "manifest.json").read_text())["sweep"]
    assert sweep["chunks_reused"] == 2 and sweep["chunks_computed"] == 0
    assert not chunks.exists()  # finished now, so removed


def test_keep_chunks_needs_a_chunked_kind(tmp_path, capsys):
    path = tmp_path / "cpg.yaml"
    path.write_text("name: c\nkind: cpg_analysis\n")
    assert main(["run", str(path), "--out", str(tmp_path / "o"), "--keep-chunks"]) == 2
    assert "--keep-chunks: kind 'cpg_analysis' has no chunked sweep" in capsys.readouterr().err
