"""Structure analysis: similarity index, kinematic invariants (the seed's example), tests."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from ocp.polynomials.structure import (
    analyse_structures,
    fractional_complexity,
    kinematic_invariant,
    pair_test,
    similarity_index,
)
from ocp.polynomials.terms import derivative_structure, integral_structure, monomials


def test_similarity_index():
    a = {(0, 0), (1, 0), (1, 2)}
    b = {(0, 0), (1, 0), (0, 3), (2, 0)}
    assert similarity_index(a, b) == pytest.approx(100 * 2 / 5)
    assert similarity_index(a, a) == 100.0
    assert similarity_index(a, {(5, 0)}) == 0.0


def test_invariant_of_the_seeds_example():
    """L = C1 x1 x2^2 + C2 x1^2 x2 + C3 x1^3 + C4 x1 + C5 x2 + C6: nonzero v9, v12, v16."""
    c = [0.3, -0.2, 0.5, 1.0, -2.0, 7.0]
    terms = [(1, 2), (2, 1), (3, 0), (1, 0), (0, 1), (0, 0)]
    v = kinematic_invariant(terms, c)
    raw = np.zeros(18)
    raw[8], raw[11], raw[15] = 0.5, 3.0, 0.5  # 1-based v9 = (1,2), v12 = (1), v16 = (3)
    np.testing.assert_allclose(v, raw / np.linalg.norm(raw))
    assert np.linalg.norm(v) == pytest.approx(1.0)


@given(st.sets(st.sampled_from(monomials(3, 4)), min_size=1, max_size=12), st.integers(0, 2))
def test_derivative_of_integral_is_the_structure(structure, i):
    assert derivative_structure(integral_structure(structure, i, 3), i) == set(structure)


def test_fractional_complexity():
    assert fractional_complexity(21, 2) == 1.0
    assert fractional_complexity(126, 4) == pytest.approx(1.0)


def test_pair_test_detects_closer_related_pairs():
    rng = np.random.default_rng(0)
    group = np.repeat([0, 1, 2, 3], 6)
    centres = rng.normal(size=(4, 18)) * 3
    x = centres[group] + rng.normal(size=(24, 18)) * 0.3
    d = np.linalg.norm(x[:, None] - x[None], axis=2)
    related = group[:, None] == group[None]
    res = pair_test("group", d, related)
    assert res.mann_whitney_p < 1e-6 and res.sign_test_closer == res.sign_test_n == 24
    shuffled = pair_test("none", d, related[np.ix_(rng.permutation(24), np.arange(24))])
    assert shuffled.mann_whitney_p > res.mann_whitney_p


def test_analyse_structures_shapes_and_bad_input():
    terms = [[(1, 0), (0, 2)], [(2, 0), (1, 1)], [(1, 0), (3, 0)], [(0, 1), (1, 1)]]
    coefs = [[1.0, 0.5], [0.2, 0.1], [1.0, -0.3], [0.7, 0.7]]
    an = analyse_structures(["a", "b", "c", "d"], terms, coefs)
    assert an.invariants.shape == (4, 18) and an.distances.shape == (4, 4)
    assert an.linkage.shape == (3, 4)
    assert an.explained_variance.sum() == pytest.approx(1.0)
    with pytest.raises(ValueError, match="^names: "):
        analyse_structures(["a", "b"], terms[:2], coefs[:2])
    with pytest.raises(ValueError, match="^terms: "):
        kinematic_invariant([(6, 0)], [1.0])
