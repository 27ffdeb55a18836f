"""Whole-model polynomial set: every muscle's length and moment arms in one call.

All muscles share one global normalisation x = 2 (q - q_min) / (q_max - q_min) - 1 over
the model's DOFs, one table of unique monomials (each computed once per posture) and one
sparse coefficient matrix A mapping monomials to outputs: the n_muscles lengths followed
by the nonzero moment-arm entries (muscle, DOF). Three evaluators share that table:
numpy (``evaluate``), CasADi expressions (``casadi_function``) and compiled C
(``ocp.polynomials.codegen.compile_set``).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.sparse as sp

from ocp.polynomials.fit import MusclePolynomial, OutOfRange, normalise_postures

Factors = tuple[tuple[int, int], ...]  # ((global dof, power), ...) sorted by dof


def _pairwise_sum(parts: list[Any]) -> Any:
    """Balanced-tree sum: short dependency chains in generated code, pairwise round-off."""
    if not parts:
        return 0.0
    while len(parts) > 1:
        nxt = [parts[k] + parts[k + 1] for k in range(0, len(parts) - 1, 2)]
        if len(parts) % 2:
            nxt.append(parts[-1])
        parts = nxt
    return parts[0]


@dataclass
class PolynomialSet:
    """Polynomials of all muscles of a model over the model's DOFs.

    Attributes:
        muscles: one ``MusclePolynomial`` per muscle.
        dof_index: per muscle, the global indices of the DOFs its polynomial spans.
        dof_names: the model's DOF names (n_dofs).
        q_min, q_max: (n_dofs,) the model's ranges; each muscle's range must match them.
        out_of_range: "error", "warn" or "ignore" for postures outside [q_min, q_max].
    """

    muscles: list[MusclePolynomial]
    dof_index: list[np.ndarray]
    dof_names: list[str]
    q_min: np.ndarray
    q_max: np.ndarray
    out_of_range: OutOfRange = "error"
    _table: dict[str, Any] = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        if len(self.muscles) != len(self.dof_index):
            raise ValueError(
                f"dof_index: expected one index array per muscle ({len(self.muscles)}), "
                f"got {len(self.dof_index)}"
            )
        self.q_min = np.asarray(self.q_min, dtype=float)
        self.q_max = np.asarray(self.q_max, dtype=float)
        self.dof_index = [np.asarray(ix, dtype=int) for ix in self.dof_index]
        for p, ix in zip(self.muscles, self.dof_index, strict=True):
            if ix.shape != (p.d,) or np.any(ix < 0) or np.any(ix >= self.n_dofs):
                raise ValueError(
                    f"dof_index: muscle {p.name!r} needs {p.d} indices < {self.n_dofs}"
                )
            if not (np.allclose(p.q_min, self.q_min[ix]) and np.allclose(p.q_max, self.q_max[ix])):
                raise ValueError(
                    f"q_min, q_max: muscle {p.name!r} was fitted on another range; all muscles "
                    "must share the model's DOF ranges"
                )
        self._build()

    @property
    def n_dofs(self) -> int:
        return len(self.dof_names)

    @property
    def n_muscles(self) -> int:
        return len(self.muscles)

    @property
    def muscle_names(self) -> list[str]:
        return [p.name for p in self.muscles]

    def _build(self) -> None:
        mono: dict[Factors, int] = {(): 0}
        rows, cols, vals = [], [], []
        offsets = np.zeros(self.n_muscles)
        entries: list[tuple[int, int]] = []

        def col(term: tuple[int, ...], ix: np.ndarray) -> int:
            f = tuple((int(ix[i]), int(e)) for i, e in enumerate(term) if e > 0)
            f = tuple(sorted(f))
            if f not in mono:
                mono[f] = len(mono)
            return mono[f]

        for m, (p, ix) in enumerate(zip(self.muscles, self.dof_index, strict=True)):
            offsets[m] = p.length_offset
            for t, c in zip(p.length_terms, p.length_coefficients, strict=True):
                rows.append(m)
                cols.append(col(t, ix))
                vals.append(p.length_scale * c)
        out = self.n_muscles
        for m, (p, ix) in enumerate(zip(self.muscles, self.dof_index, strict=True)):
            for i in range(p.d):
                if not p.moment_arm_terms[i]:
                    continue
                entries.append((m, int(ix[i])))
                for t, c in zip(p.moment_arm_terms[i], p.moment_arm_coefficients[i], strict=True):
                    rows.append(out)
                    cols.append(col(t, ix))
                    vals.append(p.moment_arm_scale[i] * c)
                out += 1
        factors = [f for f, _ in sorted(mono.items(), key=lambda kv: kv[1])]
        max_f = max((len(f) for f in factors), default=1) or 1
        f_dof = np.zeros((len(factors), max_f), dtype=int)
        f_pow = np.zeros((len(factors), max_f), dtype=int)
        for k, f in enumerate(factors):
            for s, (j, e) in enumerate(f):
                f_dof[k, s], f_pow[k, s] = j, e
        a = sp.csr_matrix((vals, (rows, cols)), shape=(out, len(factors)))
        a.sum_duplicates()
        self._table = {
            "factors": factors,
            "f_dof": f_dof,
            "f_pow": f_pow,
            "a": a,
            "a_t": a.T.tocsr(),
            "offsets": offsets,
            "entries": np.asarray(entries, dtype=int).reshape(-1, 2),
            "max_power": int(f_pow.max(initial=0)),
        }

    def evaluation_table(self) -> dict[str, Any]:
        """The shared table: ``factors`` (monomials as ((dof, power), ...)), ``a`` (CSR
        coefficients, rows = lengths then moment-arm entries), ``offsets``, ``entries``."""
        return self._table

    @property
    def n_monomials(self) -> int:
        return len(self._table["factors"])

    @property
    def n_coefficients(self) -> int:
        """Stored coefficients (nonzeros of A) plus the length offsets."""
        return int(self._table["a"].nnz) + self.n_muscles

    @property
    def coefficient_kilobytes(self) -> float:
        """Memory of the coefficients in float64 (KB = 1000 bytes)."""
        return 8.0 * self.n_coefficients / 1000.0

    def _check(self, q: Any) -> tuple[np.ndarray, bool]:
        arr = np.asarray(q, dtype=float)
        single = arr.ndim == 1
        arr = np.atleast_2d(arr)
        if arr.ndim != 2 or arr.shape[1] != self.n_dofs:
            raise ValueError(
                f"q: expected shape ({self.n_dofs},) or (N, {self.n_dofs}), got {arr.shape}"
            )
        if not np.all(np.isfinite(arr)):
            raise ValueError("q: contains NaN or inf; only finite values are allowed")
        return arr, single

    def evaluate(self, q: Any, chunk: int = 4096) -> tuple[np.ndarray, np.ndarray]:
        """numpy: q (N, n_dofs) -> lengths (N, n_muscles), moment_arms (N, n_muscles, n_dofs).

        A single posture (n_dofs,) gives (n_muscles,) and (n_muscles, n_dofs).
        Same API as ``ocp.kinematics.ExactKinematics.evaluate``.
        """
        arr, single = self._check(q)
        x = normalise_postures(arr, self.q_min, self.q_max, self.out_of_range)
        t = self._table
        n = x.shape[0]
        lengths = np.empty((n, self.n_muscles))
        moments = np.zeros((n, self.n_muscles, self.n_dofs))
        ent = t["entries"]
        for s in range(0, n, chunk):
            xs = x[s : s + chunk]
            pw = np.ones((xs.shape[0], self.n_dofs, t["max_power"] + 1))
            for p in range(1, t["max_power"] + 1):
                pw[:, :, p] = pw[:, :, p - 1] * xs
            mono = pw[:, t["f_dof"], t["f_pow"]].prod(axis=2)
            out = np.asarray(mono @ t["a_t"])
            lengths[s : s + chunk] = t["offsets"] + out[:, : self.n_muscles]
            if len(ent):
                moments[s : s + chunk, ent[:, 0], ent[:, 1]] = out[:, self.n_muscles :]
        if single:
            return lengths[0], moments[0]
        return lengths, moments

    def casadi_expressions(self, q: Any) -> tuple[Any, Any]:
        """CasADi SX or MX expressions (L (n_muscles,), M (n_muscles, n_dofs)) of a symbol q.

        M keeps the structural zeros of the muscles' spans.
        """
        import casadi as ca

        t = self._table
        x = 2.0 * (q - ca.DM(self.q_min)) / ca.DM(self.q_max - self.q_min) - 1.0
        cache: dict[Factors, Any] = {(): 1.0}

        def mono(f: Factors) -> Any:
            if f in cache:
                return cache[f]
            j, e = f[-1]
            rest = f[:-1] + (((j, e - 1),) if e > 1 else ())
            cache[f] = mono(rest) * x[j]
            return cache[f]

        monos = [mono(f) for f in t["factors"]]
        a = t["a"]
        outs = []
        for r in range(a.shape[0]):
            lo, hi = a.indptr[r], a.indptr[r + 1]
            parts = [
                float(v) * monos[c] for c, v in zip(a.indices[lo:hi], a.data[lo:hi], strict=True)
            ]
            outs.append(_pairwise_sum(parts))
        lengths = ca.vertcat(*[float(t["offsets"][m]) + outs[m] for m in range(self.n_muscles)])
        moments = type(q).zeros(self.n_muscles, self.n_dofs)
        for k, (m, j) in enumerate(t["entries"]):
            moments[int(m), int(j)] = outs[self.n_muscles + k]
        return lengths, moments

    def casadi_function(self, name: str = "muscle_kinematics") -> Any:
        """casadi.Function q (n_dofs,) -> (L (n_muscles,), M (n_muscles, n_dofs)), SX-based."""
        import casadi as ca

        q = ca.SX.sym("q", self.n_dofs)
        lengths, moments = self.casadi_expressions(q)
        return ca.Function(name, [q], [lengths, moments], ["q"], ["L", "M"])

    def to_json(self) -> str:
        return json.dumps(
            {
                "dof_names": list(self.dof_names),
                "q_min": self.q_min.tolist(),
                "q_max": self.q_max.tolist(),
                "dof_index": [ix.tolist() for ix in self.dof_index],
                "muscles": [p.to_dict() for p in self.muscles],
                "out_of_range": self.out_of_range,
            }
        )

    @classmethod
    def from_json(cls, text: str) -> PolynomialSet:
        """A set written by :meth:`to_json`.

        Parameters
        ----------
        text
            The JSON text: an object with muscles, dof_index, dof_names, q_min, q_max.

        Returns
        -------
        PolynomialSet
            The set.

        Raises
        ------
        ValueError
            If the text is not JSON, not an object, or misses a field.
        """
        try:
            data = json.loads(text)
        except json.JSONDecodeError as err:
            raise ValueError(f"json: not valid JSON ({err.msg} at line {err.lineno})") from None
        if not isinstance(data, dict) or not all(
            isinstance(m, dict) for m in data.get("muscles", [])
        ):
            raise ValueError(
                "json: expected a PolynomialSet object (muscles, dof_index, dof_names, q_min, "
                f"q_max), got a {type(data).__name__}"
            )
        try:
            return cls(
                muscles=[MusclePolynomial.from_dict(m) for m in data["muscles"]],
                dof_index=[np.asarray(ix, dtype=int) for ix in data["dof_index"]],
                dof_names=list(data["dof_names"]),
                q_min=np.asarray(data["q_min"], dtype=float),
                q_max=np.asarray(data["q_max"], dtype=float),
                out_of_range=data.get("out_of_range", "error"),
            )
        except KeyError as err:
            raise ValueError(f"json: missing field {err.args[0]!r} of a PolynomialSet") from err

    @classmethod
    def from_muscles(
        cls,
        muscles: Sequence[MusclePolynomial],
        dof_names: Sequence[str],
        q_min: Any,
        q_max: Any,
        out_of_range: OutOfRange = "error",
    ) -> PolynomialSet:
        """Build from muscles whose ``dof_names`` name the DOFs they span."""
        lookup = {n: i for i, n in enumerate(dof_names)}
        index = []
        for p in muscles:
            missing = [n for n in p.dof_names if n not in lookup]
            if missing or len(p.dof_names) != p.d:
                raise ValueError(
                    f"dof_names: muscle {p.name!r} needs {p.d} DOF names among the model's; "
                    f"unknown: {missing}"
                )
            index.append(np.array([lookup[n] for n in p.dof_names], dtype=int))
        return cls(list(muscles), index, list(dof_names), q_min, q_max, out_of_range)
