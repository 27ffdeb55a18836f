"""The 40-digit reference of the CPG first cycle (ocp/cpg/reference.py)."""

from __future__ import annotations

from decimal import Decimal, localcontext

import numpy as np
import pytest
import scipy.linalg

from ocp.cpg.oscillator import CPGParams, step_cycle
from ocp.cpg.reference import expm_decimal, reference_first_cycle

SEED = CPGParams.from_seed_table()


@pytest.mark.parametrize(
    "m",
    [
        [[0.3, 0.2, 0.7], [0.2, 0.3, -0.3], [0.0, 0.0, 0.0]],
        [[-0.2, 2.0, 1.0], [-1.5, 0.1, 0.5], [0.0, 0.0, 0.0]],  # complex eigenvalues
        [[4.0, 3.0, 2.0], [-1.0, 2.5, 0.1], [0.0, 0.0, 0.0]],  # needs scaling and squaring
    ],
)
def test_decimal_expm_matches_scipy(m):
    with localcontext() as ctx:
        ctx.prec = 50
        got = expm_decimal([[Decimal(v) for v in row] for row in m], 40)
    np.testing.assert_allclose(
        np.array(got, dtype=float), scipy.linalg.expm(np.array(m)), rtol=1e-12, atol=1e-12
    )  # scipy Pade: ~1e-13


def test_decimal_expm_group_property_at_high_precision():
    """e^{M} e^{M} = e^{2M} to far beyond double precision."""
    m = [[Decimal("0.7"), Decimal("-1.3")], [Decimal("0.4"), Decimal("0.2")]]
    with localcontext() as ctx:
        ctx.prec = 60
        e1 = expm_decimal(m, 50)
        e2 = expm_decimal([[2 * v for v in row] for row in m], 50)
        sq = [[sum(e1[i][k] * e1[k][j] for k in range(2)) for j in range(2)] for i in range(2)]
        assert max(abs(sq[i][j] - e2[i][j]) for i in range(2) for j in range(2)) < Decimal("1e-40")


@pytest.mark.parametrize("u", [0.1, 0.66, 1.5])
def test_analytic_first_cycle_is_exact_to_rounding(u):
    ref = np.array(reference_first_cycle(SEED, u))
    c = step_cycle(SEED, u, steady=False)
    got = np.array([c.left.swing, c.left.stance, c.right.swing, c.right.stance])
    np.testing.assert_allclose(got, ref, rtol=0, atol=2e-15)
    rk = step_cycle(SEED, u, steady=False, method="rk4", dt=1e-2, interpolation="linear")
    got_rk = np.array([rk.left.swing, rk.left.stance, rk.right.swing, rk.right.stance])
    assert np.max(np.abs(got_rk - ref)) > 1e-8  # the reference tells a coarse solver apart


def test_reference_rejects_an_incomplete_cycle():
    weak = CPGParams(**{**SEED.__dict__, "u0f": -5.0, "u0e": -5.0})
    with pytest.raises(ValueError, match="^params:"):
        reference_first_cycle(weak, 0.1)
