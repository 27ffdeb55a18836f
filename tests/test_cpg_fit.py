"""CPG fit: cost Jc (eq. 4-4), the CasADi NLP declaration, validation, SciPy route."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from ocp.cpg.cost import (
    FIT_NAMES,
    CostWeights,
    Gait,
    cost_from_gait,
    cost_jc,
    fit_bounds,
    params_from_fit_vector,
)
from ocp.cpg.oscillator import CPGParams, periodic_cycle
from ocp.cpg.phenomenology import FIT_INPUTS, goslow_speed
from problems.cpg_fit import cpg_fit_nlp, validate
from solvers.cpg_scipy import ScipyRouteOptions, basin_hopping, scipy_route
from solvers.multistart import best, multistart_nlp
from solvers.nlp import solve_nlp

SEED = CPGParams.from_seed_table()


def test_table1_walks_like_a_cat():
    """docs/spec.md, section 3.10 check: Goslow speed close to u, phases close to Halbertsma."""
    for u in (0.38, 0.66, 0.94, 1.22, 1.5):
        cyc = periodic_cycle(SEED, u)
        assert cyc.status == "ok"
        assert goslow_speed(cyc.left.cycle_duration) == pytest.approx(u, rel=0.12)
    assert cost_jc(SEED).total < 0.02


def test_cost_parts_of_an_exact_halbertsma_gait_vanish():
    tc = np.linspace(1.9, 0.6, 6)
    sw, st = 0.168 + 0.0938 * tc, -0.168 + 0.9062 * tc
    ok = np.ones(6, dtype=bool)
    gait = Gait(FIT_INPUTS, sw, st, sw, st, np.zeros(6), ok, ok)
    parts = cost_from_gait(gait)
    assert parts.H == pytest.approx(0.0, abs=1e-20) and parts.C == 0.0 and parts.O == 0.0
    v = goslow_speed(tc)
    m = ((v.min() - 0.1) ** 2 + (v.max() - 1.5) ** 2) / 1.4**2
    assert parts.M == pytest.approx(m / (1 + m))
    assert parts.total == pytest.approx(0.7 * parts.M)


def test_failed_inputs_count_as_one():
    nan = np.full(6, np.nan)
    bad = np.zeros(6, dtype=bool)
    parts = cost_from_gait(Gait(FIT_INPUTS, nan, nan, nan, nan, nan, bad, bad))
    assert (parts.H, parts.M, parts.O, parts.C) == (1.0, 1.0, 1.0, 1.0)
    assert parts.total == pytest.approx(1 + 0.7 + 2 + 0.4)
    assert CostWeights.asymmetric().k2 == 0.0 and CostWeights.asymmetric().k4 == 0.0


def test_nlp_at_table1_is_feasible_and_matches_simulated_cost():
    fit = cpg_fit_nlp()
    fg = ca.Function("fg", [fit.program.x], [fit.program.f, fit.program.g])
    f, g = (np.asarray(v).ravel() for v in fg(fit.program.x0))
    n_eq = 4 * FIT_INPUTS.size
    assert np.max(np.abs(g[:n_eq])) < 1e-10
    parts = cost_jc(SEED)
    assert f[0] == pytest.approx(parts.H + 0.7 * parts.M, rel=1e-9)


def test_nlp_multiplier_constraint_equals_simulated_multiplier():
    fit = cpg_fit_nlp(max_multiplier=0.9)
    g = np.asarray(ca.Function("g", [fit.program.x], [fit.program.g])(fit.program.x0)).ravel()
    sim = [periodic_cycle(SEED, float(u)).multiplier for u in FIT_INPUTS]
    np.testing.assert_allclose(g[-FIT_INPUTS.size :], sim, rtol=1e-4)


def test_nlp_optimum_is_validated_by_the_simulator():
    fit = cpg_fit_nlp(max_multiplier=0.9)
    res = solve_nlp(fit.program)
    assert res.success
    val = validate(fit, res.x, res.objective)
    assert val.valid and val.stable
    assert val.cost.total == pytest.approx(res.objective, rel=1e-4, abs=1e-9)
    assert res.objective < cost_jc(SEED).total


def test_multistart_keeps_every_result():
    fit = cpg_fit_nlp()
    lo, hi = fit_bounds()
    rng = np.random.default_rng(3)
    starts = [fit.start(params_from_fit_vector(rng.uniform(lo, hi))) for _ in range(2)]
    results = multistart_nlp(fit.program, starts)
    assert [r.extra["start"] for r in results] == [0, 1]
    b = best(results)
    assert b is None or b.objective == min(r.objective for r in results if r.success)


def test_scipy_route_improves_on_its_brute_force_start():
    calls = []

    def quadratic(x):
        calls.append(1)
        return float(np.sum((x - 0.3) ** 2))

    lo, hi = np.zeros(3), np.ones(3)
    out = scipy_route(
        quadratic, lo, hi, seed=1, options=ScipyRouteOptions(n_brute=8, niter=1, local_maxiter=50)
    )
    assert [r.solver for r in out] == [
        f"basinhopping+{m}" for m in ("COBYLA", "L-BFGS-B", "Powell", "TNC")
    ]
    for r in out:
        assert r.objective <= r.extra["brute_cost"] + 1e-12
        assert np.all((r.x >= lo) & (r.x <= hi))
    assert min(r.objective for r in out) < 1e-6
    with pytest.raises(ValueError, match="^method:"):
        basin_hopping(quadratic, lo, lo, hi, "nelder", ScipyRouteOptions(), 0)


def test_fit_vector_roundtrip():
    z = np.array([getattr(SEED, n) for n in FIT_NAMES])
    assert params_from_fit_vector(z) == SEED
