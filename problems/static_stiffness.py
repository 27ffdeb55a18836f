"""Static CME rows for batches of postures, with exact or central-difference stiffness rows.

docs/spec.md, section 2.5, eq. 3-9/3-10: the stiffness of cDOF i is K_i = -d tau_i/d q_i of the net
muscle torque (active plus passive). At a static posture (qdot = 0, so FV = 1 and
dFV/dq = 0) with tau = -M^T F:

    A_ij        = -M_ji Fmax_j FL(L_j)                               (torque rows)
    dA_ij/dq_i  = -Fmax_j (dM_ji/dq_i FL_j + M_ji^2 FL'(L_j))          (stiffness rows)
    dtau_pass_i/dq_i = -sum_j Fpass_j (dM_ji/dq_i FP_j + M_ji^2 FP'(L_j))

and the stiffness row is sum_j (dA_ij/dq_i) a_j + dtau_pass_i/dq_i = -K*_i, i.e.
``stiffness_matrix @ a = stiffness_target`` with target -K*_i - dtau_pass_i/dq_i.

- ``exact_rows``: dM_ji/dq_i analytic from the polynomial set (derivatives of its
  monomials; in ``exact`` mode M = dL/dq term by term, so this is d^2 L/dq_i^2 exactly).
  ``casadi_stiffness_function`` builds the same quantity by CasADi AD through
  ``PolynomialSet.casadi_expressions`` and the Hill formulas of ``ocp.muscle``; the tests
  check both against each other and against central differences.
- ``problems.static_cme.central_difference_rows``: the seed's method (dq_i = 1% of ROM,
  d tau_inv/dq = 0), for any kinematics provider; both give ``StaticRows``.
"""

from __future__ import annotations

import math

import numpy as np

from ocp.muscle import force_length, force_passive
from ocp.parameters import MuscleParameters
from ocp.polynomials.fit import normalise_postures
from ocp.polynomials.sets import PolynomialSet
from problems.static_cme import StaticRows


def _check_batch(name: str, x: np.ndarray) -> None:
    if not np.all(np.isfinite(x)):
        raise ValueError(f"{name}: contains NaN or inf")


class PolynomialDerivatives:
    """Lengths, moment arms and dM_ji/dq_i at the cDOFs, analytic from a polynomial set.

    d/dx_i of a monomial with factor x_i^e is e x_i^(e-1) times the rest, itself a
    monomial: one extended monomial table and one sparse matrix (monomials -> the
    n_muscles x n_c derivatives) are built once, so a batch costs about one extra
    polynomial evaluation. In ``exact`` mode (M = dL/dq term by term) this is d^2L/dq_i^2.
    """

    def __init__(self, pset: PolynomialSet, dofs: np.ndarray) -> None:
        import scipy.sparse as sp

        self.pset, self.dofs = pset, np.asarray(dofs, dtype=int)
        t = pset.evaluation_table()
        n_m = pset.n_muscles
        chain = 2.0 / (pset.q_max - pset.q_min)
        position = {int(d): k for k, d in enumerate(self.dofs)}
        index: dict[tuple, int] = {}
        rows, cols, vals = [], [], []
        a = t["a"]
        for e, (muscle, dof) in enumerate(t["entries"]):
            if int(dof) not in position:
                continue
            k = position[int(dof)]
            r = n_m + e
            for c, v in zip(
                a.indices[a.indptr[r] : a.indptr[r + 1]],
                a.data[a.indptr[r] : a.indptr[r + 1]],
                strict=True,
            ):
                f = dict(t["factors"][c])
                power = f.get(int(dof), 0)
                if power == 0:
                    continue
                if power == 1:
                    del f[int(dof)]
                else:
                    f[int(dof)] = power - 1
                key = tuple(sorted(f.items()))
                col = index.setdefault(key, len(index))
                rows.append(col)
                cols.append(int(muscle) * len(self.dofs) + k)
                vals.append(float(v) * power * chain[int(dof)])
        factors = list(index)
        width = max((len(f) for f in factors), default=1) or 1
        self._f_dof = np.zeros((len(factors), width), dtype=int)
        self._f_pow = np.zeros((len(factors), width), dtype=int)
        for m, f in enumerate(factors):
            for s, (j, e) in enumerate(f):
                self._f_dof[m, s], self._f_pow[m, s] = j, e
        self._max_power = int(self._f_pow.max(initial=0))
        self._d = sp.csr_matrix((vals, (rows, cols)), shape=(len(factors), n_m * len(self.dofs)))
        self._d.sum_duplicates()
        # lengths and the moment arms at the cDOFs only: rows of A regrouped into one sparse
        # (monomials -> n_m + n_m n_c) matrix, so no (N, n_m, n_dofs) array is filled
        a_coo = a.tocoo()
        keep_row = np.full(a.shape[0], -1)
        keep_row[:n_m] = np.arange(n_m)
        for e, (muscle, dof) in enumerate(t["entries"]):
            if int(dof) in position:
                keep_row[n_m + e] = n_m + int(muscle) * len(self.dofs) + position[int(dof)]
        sel = keep_row[a_coo.row] >= 0
        self._lm = sp.csr_matrix(
            (a_coo.data[sel], (a_coo.col[sel], keep_row[a_coo.row[sel]])),
            shape=(a.shape[1], n_m * (1 + len(self.dofs))),
        )

    def evaluate_controlled(
        self, q: np.ndarray, chunk: int = 4096
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q (N, n_dofs) -> lengths (N, n_m), moment arms at the cDOFs (N, n_m, n_c) and
        dmoment (N, n_m, n_c): ``evaluate`` without the other DOFs' moment arms."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        _check_batch("q", q)
        t = self.pset.evaluation_table()
        x = normalise_postures(q, self.pset.q_min, self.pset.q_max, self.pset.out_of_range)
        n_m, n_c = self.pset.n_muscles, len(self.dofs)
        lm = np.empty((q.shape[0], n_m * (1 + n_c)))
        out = np.empty((q.shape[0], n_m * n_c))
        top = max(self._max_power, int(t["max_power"]))
        for s in range(0, q.shape[0], chunk):
            xs = x[s : s + chunk]
            pw = np.ones((xs.shape[0], self.pset.n_dofs, top + 1))
            for p in range(1, top + 1):
                pw[:, :, p] = pw[:, :, p - 1] * xs
            mono = pw[:, t["f_dof"], t["f_pow"]].prod(axis=2)
            lm[s : s + chunk] = np.asarray(self._lm.T @ mono.T).T
            mono = pw[:, self._f_dof, self._f_pow].prod(axis=2)
            out[s : s + chunk] = np.asarray(self._d.T @ mono.T).T
        lengths = t["offsets"] + lm[:, :n_m]
        return lengths, lm[:, n_m:].reshape(-1, n_m, n_c), out.reshape(-1, n_m, n_c)

    def evaluate(
        self, q: np.ndarray, chunk: int = 4096
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q (N, n_dofs) -> lengths (N, n_m), moment_arms (N, n_m, n_dofs),
        dmoment (N, n_m, n_c) with dmoment[:, j, k] = dM_{j, dofs[k]}/dq_{dofs[k]}."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        _check_batch("q", q)
        lengths, moment_arms = self.pset.evaluate(q, chunk=chunk)
        x = normalise_postures(q, self.pset.q_min, self.pset.q_max, self.pset.out_of_range)
        n_m, n_c = self.pset.n_muscles, len(self.dofs)
        out = np.empty((q.shape[0], n_m * n_c))
        for s in range(0, q.shape[0], chunk):
            xs = x[s : s + chunk]
            pw = np.ones((xs.shape[0], self.pset.n_dofs, self._max_power + 1))
            for p in range(1, self._max_power + 1):
                pw[:, :, p] = pw[:, :, p - 1] * xs
            mono = pw[:, self._f_dof, self._f_pow].prod(axis=2)
            out[s : s + chunk] = np.asarray(self._d.T @ mono.T).T
        return lengths, moment_arms, out.reshape(q.shape[0], n_m, n_c)


def polynomial_derivatives(
    pset: PolynomialSet, q: np.ndarray, dofs: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One-shot ``PolynomialDerivatives(pset, dofs).evaluate(q)``."""
    return PolynomialDerivatives(pset, dofs).evaluate(q)


def _fl_slope(params: MuscleParameters, lengths: np.ndarray) -> np.ndarray:
    span = params.l_max - params.l_min
    ln = (lengths - params.l_min) / span
    raw = 2.5 * ln - 1.25 * ln * ln
    return np.where(raw > 0, (2.5 - 2.5 * ln) / span, 0.0)


def _fp_slope(params: MuscleParameters, lengths: np.ndarray) -> np.ndarray:
    span = params.l_max - params.l_min
    stretch = lengths - params.l_pass
    return np.where(
        stretch > 0, 2.0 / span * np.exp(2.0 * np.maximum(stretch, 0) / span) / (math.e - 1.0), 0.0
    )


def exact_rows(
    params: MuscleParameters,
    lengths: np.ndarray,
    moment_arms: np.ndarray,
    dmoment: np.ndarray,
    tau_inverse: np.ndarray,
    dofs: np.ndarray,
) -> StaticRows:
    """Static rows with the exact stiffness derivative (module docstring).

    lengths (N, n_m), moment_arms (N, n_m, n_dofs), dmoment (N, n_m, n_c) as from
    ``polynomial_derivatives``, tau_inverse (N, n_c) the inverse-dynamics torque at ``dofs``.
    """
    for name, arr in (("lengths", lengths), ("moment_arms", moment_arms), ("dmoment", dmoment)):
        _check_batch(name, arr)
    _check_batch("tau_inverse", tau_inverse)
    m = moment_arms[:, :, dofs]  # (N, n_m, n_c)
    fl = force_length(lengths, params.l_min, params.l_max)
    fp = force_passive(lengths, params.l_pass, params.l_min, params.l_max)
    gain = params.f_max * fl  # FV = 1 at qdot = 0
    a_mat = -np.transpose(m, (0, 2, 1)) * gain[:, None, :]
    tau_pass = -np.einsum("nmi,nm->ni", m, params.f_pass * fp)
    dgain = (
        dmoment * (params.f_max * fl)[:, :, None]
        + m * m * (params.f_max * _fl_slope(params, lengths))[:, :, None]
    )
    s_mat = -np.transpose(dgain, (0, 2, 1))
    dpass = -(
        dmoment * (params.f_pass * fp)[:, :, None]
        + m * m * (params.f_pass * _fp_slope(params, lengths))[:, :, None]
    ).sum(axis=1)
    return StaticRows(a_mat, tau_inverse - tau_pass, tau_pass, s_mat, dpass, moment_arms=m)


def casadi_stiffness_function(pset: PolynomialSet, params: MuscleParameters, dofs: np.ndarray):
    """CasADi AD of the net static torque: q -> (dA/dq rows (n_c, n_m), dtau_pass/dq (n_c,)).

    Built from ``pset.casadi_expressions`` and the Hill formulas of ``ocp.muscle`` (FV = 1);
    slow (SX, one posture per call) and used to check ``exact_rows``.
    """
    import casadi as ca

    q = ca.SX.sym("q", pset.n_dofs)
    a = ca.SX.sym("a", pset.n_muscles)
    lengths, moments = pset.casadi_expressions(q)
    fl = force_length(lengths, ca.DM(params.l_min), ca.DM(params.l_max))
    fp = force_passive(lengths, ca.DM(params.l_pass), ca.DM(params.l_min), ca.DM(params.l_max))
    active = ca.DM(params.f_max) * fl * a
    passive = ca.DM(params.f_pass) * fp
    s_rows, d_pass = [], []
    for dof in np.asarray(dofs):
        tau_a = -ca.dot(moments[:, int(dof)], active)
        tau_p = -ca.dot(moments[:, int(dof)], passive)
        s_rows.append(ca.jacobian(ca.jacobian(tau_a, q[int(dof)]), a))
        d_pass.append(ca.jacobian(tau_p, q[int(dof)]))
    return ca.Function("static_stiffness", [q, a], [ca.vertcat(*s_rows), ca.vertcat(*d_pass)])


def compare_stiffness_rows(
    exact: StaticRows,
    central: StaticRows,
    dof_names: list[str],
    k_star: np.ndarray,
    activation: np.ndarray | None = None,
) -> list[dict[str, float | str | int]]:
    """Exact vs central-difference stiffness rows of the same N postures, per cDOF.

    Per cDOF k: the median and max over postures of max_j |S_kj - S'_kj| / max_j |S_kj|,
    of |dtau_pass/dq - its difference quotient| (N m/rad) and, with ``activation`` (N,
    n_muscles), of the measured stiffness K_k (eq. 3-9) of both row sets in % of K*_k.
    """
    out = []
    for k, d in enumerate(dof_names):
        diff = np.abs(exact.stiffness_matrix[:, k] - central.stiffness_matrix[:, k])
        ref = np.abs(exact.stiffness_matrix[:, k]).max(axis=1)
        pdiff = np.abs(exact.passive_stiffness[:, k] - central.passive_stiffness[:, k])
        row = {
            "dof": d,
            "postures": len(diff),
            "row_rel_diff_median": float(np.median(diff.max(axis=1) / ref)),
            "row_rel_diff_max": float((diff.max(axis=1) / ref).max()),
            "passive_diff_median_nm_per_rad": float(np.median(pdiff)),
            "passive_diff_max_nm_per_rad": float(pdiff.max()),
        }
        if activation is not None:
            ke = exact.measured_stiffness(activation)[:, k]
            kf = central.measured_stiffness(activation)[:, k]
            rel = np.abs(ke - kf) / k_star[k]
            row["k_measured_diff_median_pct_kstar"] = 100.0 * float(np.median(rel))
            row["k_measured_diff_max_pct_kstar"] = 100.0 * float(rel.max())
        out.append(row)
    return out
