"""Whole-model polynomial set: numpy vs per-muscle, CasADi and compiled evaluators agree."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ocp.polynomials.codegen import compile_set, fast_evaluator
from ocp.polynomials.fit import fit_muscle
from ocp.polynomials.sets import PolynomialSet

N_DOFS = 5
LO = np.array([-0.5, -1.0, 0.0, -0.2, -1.5])
HI = np.array([1.2, 1.0, 1.6, 0.4, 0.5])


def _muscle(ix: list[int], mode: str, name: str, rng: np.random.Generator):
    ix_arr = np.array(ix)
    d = len(ix)
    g = np.linspace(-1, 1, 6)
    x = np.stack(np.meshgrid(*[g] * d, indexing="ij"), -1).reshape(-1, d)
    lo, hi = LO[ix_arr], HI[ix_arr]
    q = lo + (x + 1) / 2 * (hi - lo)
    w = rng.uniform(0.005, 0.02, d)
    length = 0.1 + np.sum(w * np.sin(q), axis=1) + 0.003 * np.prod(np.cos(q), axis=1)
    m = np.stack(
        [
            w[i] * np.cos(q[:, i])
            - 0.003 * np.sin(q[:, i]) * np.prod(np.cos(np.delete(q, i, 1)), axis=1)
            for i in range(d)
        ],
        1,
    )
    names = [f"dof{j}" for j in ix]
    return fit_muscle(q, length, m, lo, hi, mode=mode, name=name, dof_names=names)


@pytest.fixture(scope="module")
def pset() -> PolynomialSet:
    rng = np.random.default_rng(7)
    specs = [
        ([0], "exact"),
        ([1, 2], "constrained"),
        ([0, 3, 4], "unconstrained"),
        ([2, 4], "exact"),
    ]
    muscles = [_muscle(ix, mode, f"m{k}", rng) for k, (ix, mode) in enumerate(specs)]
    return PolynomialSet.from_muscles(muscles, [f"dof{j}" for j in range(N_DOFS)], LO, HI)


def _postures(n: int, seed: int = 0) -> np.ndarray:
    return LO + np.random.default_rng(seed).random((n, N_DOFS)) * (HI - LO)


def test_set_matches_each_muscle(pset):
    q = _postures(40)
    lengths, moments = pset.evaluate(q)
    assert lengths.shape == (40, 4) and moments.shape == (40, 4, N_DOFS)
    for m, (p, ix) in enumerate(zip(pset.muscles, pset.dof_index, strict=True)):
        np.testing.assert_allclose(lengths[:, m], p.length(q[:, ix]), rtol=0, atol=1e-14)
        np.testing.assert_allclose(moments[:, m][:, ix], p.moment_arms(q[:, ix]), atol=1e-14)
        others = np.setdiff1d(np.arange(N_DOFS), ix)
        assert np.all(moments[:, m][:, others] == 0.0)
    l1, m1 = pset.evaluate(q[5])
    np.testing.assert_allclose(l1, lengths[5], atol=1e-15)
    np.testing.assert_allclose(m1, moments[5], atol=1e-15)


def test_casadi_function_matches_numpy(pset):
    f = pset.casadi_function()
    q = _postures(5, seed=1)
    lengths, moments = pset.evaluate(q)
    for k in range(5):
        lc, mc = f(q[k])
        np.testing.assert_allclose(np.array(lc).ravel(), lengths[k], rtol=1e-13, atol=1e-14)
        np.testing.assert_allclose(np.array(mc), moments[k], rtol=1e-13, atol=1e-14)


def test_compiled_matches_numpy(pset, tmp_path):
    comp = compile_set(pset, directory=tmp_path)
    q = _postures(100, seed=2)
    lengths, moments = pset.evaluate(q)
    lc, mc = comp.evaluate(q)
    np.testing.assert_allclose(lc, lengths, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(mc, moments, rtol=1e-12, atol=1e-14)
    l1, m1 = comp.evaluate_one(q[9])
    np.testing.assert_allclose(l1, lengths[9], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(m1, moments[9], rtol=1e-12, atol=1e-14)
    assert comp.bench_ns(q[:10], reps=2) > 0.0
    again = compile_set(pset, directory=tmp_path)  # from the cache
    assert again.library == comp.library and again.compile_seconds == 0.0
    with pytest.raises(ValueError, match="^q: posture 0 DOF 'dof3'"):
        comp.evaluate(np.where(np.arange(N_DOFS) == 3, 0.5, q[0]))


def test_corrupt_cached_library_is_rebuilt(pset, tmp_path):
    comp = compile_set(pset, directory=tmp_path / "a")
    (tmp_path / "b").mkdir()
    (tmp_path / "b" / comp.library.name).write_bytes(b"not a shared object")
    again = compile_set(pset, directory=tmp_path / "b")
    assert again.compile_seconds > 0.0
    np.testing.assert_allclose(again.evaluate(_postures(3))[0], pset.evaluate(_postures(3))[0])


def test_no_compiler_falls_back_to_numpy(pset, tmp_path, monkeypatch):
    import ocp.native.toolchain

    monkeypatch.setattr(ocp.native.toolchain, "find_compiler", lambda: None)
    with pytest.warns(UserWarning, match="numpy"):
        ev = fast_evaluator(pset, tmp_path)
    assert ev is pset


def test_set_json_round_trip_and_bad_input(pset):
    back = PolynomialSet.from_json(pset.to_json())
    q = _postures(7)
    np.testing.assert_array_equal(back.evaluate(q)[1], pset.evaluate(q)[1])
    with pytest.raises(ValueError, match="^q: "):
        pset.evaluate(np.zeros(N_DOFS + 1))
    with pytest.raises(ValueError, match="^q: "):
        pset.evaluate(np.full(N_DOFS, np.nan))
    with pytest.raises(ValueError, match="^q: "):
        pset.evaluate(HI + 1.0)
    with pytest.raises(ValueError, match="^q_min, q_max: "):
        PolynomialSet(pset.muscles, pset.dof_index, pset.dof_names, LO - 0.1, HI)
    assert pset.coefficient_kilobytes > 0


@given(
    st.lists(
        st.tuples(
            st.lists(st.tuples(st.integers(0, 3), st.integers(1, 5)), max_size=4),
            st.floats(-10, 10, allow_nan=False),
        ),
        min_size=1,
        max_size=25,
    ),
    st.lists(st.floats(-1, 1, allow_nan=False), min_size=4, max_size=4),
)
@settings(max_examples=200, deadline=None)
def test_horner_expression_equals_the_monomial_sum(raw, x):
    """The generated Horner C expression is also Python: it must equal sum c prod x^e."""
    from ocp.polynomials.codegen import horner

    terms = [(tuple(sorted(dict(f).items())), c) for f, c in raw]
    direct = sum(c * np.prod([x[j] ** e for j, e in f]) for f, c in terms)
    names = {f"x{j}": x[j] for j in range(4)}
    names |= {f"p{j}_{e}": x[j] ** e for j in range(4) for e in range(2, 6)}
    value = eval(horner(terms), {}, names)  # noqa: S307 - our own generated arithmetic
    scale = sum(abs(c) for _, c in terms) or 1.0
    assert abs(value - direct) <= 1e-12 * scale


@pytest.mark.parametrize("python_entry", [True, False])
def test_single_posture_entry_points(pset, tmp_path, monkeypatch, python_entry):
    """CPython entry point and ctypes fallback: same values, input checks, range modes."""
    import ocp.polynomials.codegen as cg

    if not python_entry:
        monkeypatch.setattr(cg, "python_include", lambda: None)
    comp = compile_set(pset, directory=tmp_path)
    if python_entry and cg.python_include() is None:
        pytest.skip("no Python.h")
    assert comp.python_entry == python_entry
    q = _postures(30, seed=4)
    lengths, moments = pset.evaluate(q)
    for k in range(30):
        l1, m1 = comp.evaluate_one(q[k])
        np.testing.assert_allclose(l1, lengths[k], rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(m1, moments[k], rtol=1e-12, atol=1e-14)
    l1, _ = comp.evaluate_one(list(q[3]))  # not an array: converted
    np.testing.assert_allclose(l1, lengths[3], rtol=1e-12, atol=1e-14)
    l1, _ = comp.evaluate_one(q[3:4].astype(np.float32))
    np.testing.assert_allclose(l1, pset.evaluate(q[3].astype(np.float32))[0], rtol=1e-12)
    with pytest.raises(ValueError, match="^q: "):
        comp.evaluate_one(np.zeros(N_DOFS + 1))
    with pytest.raises(ValueError, match="^q: "):
        comp.evaluate_one(q[:2])
    bad = np.where(np.arange(N_DOFS) == 3, 0.5, q[0])
    with pytest.raises(ValueError, match="^q: posture 0 DOF 'dof3'"):
        comp.evaluate_one(bad)
    comp.pset.out_of_range = "warn"
    try:
        with pytest.warns(UserWarning, match="dof3"):
            l_bad, _ = comp.evaluate_one(bad)
    finally:
        comp.pset.out_of_range = "error"
    assert np.all(np.isfinite(l_bad))
