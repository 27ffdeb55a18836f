"""Fitted muscle polynomials written back into an ``.osim`` model as OpenSim paths.

Each exported muscle's path becomes a ``FunctionBasedPath`` over the coordinates its
polynomial spans, with a ``MultivariatePolynomialFunction`` as the length function and,
by default, one per coordinate as moment-arm functions, so that OpenSim and Moco users
get our paths.

The conversion is exact in real arithmetic; in floating point the expanded sum carries a
round-off of about 1e-16 x sum_t |c_t| |q|^t (well below 1e-12 m on AAH's joint ranges,
more for narrow ranges far from q = 0, where the expansion cancels). Our polynomials act on
normalised postures x_i = a_i q_i + b_i (a_i = 2 / (q_max,i - q_min,i),
b_i = -1 - a_i q_min,i) and give L = L_min + (L_max - L_min) sum_t c_t x^t
(``ocp.polynomials.fit.MusclePolynomial``); OpenSim's functions take the coordinates
themselves. Each monomial x^t is expanded by the binomial theorem,
prod_i (a_i q_i + b_i)^(t_i) = prod_i sum_k C(t_i, k) a_i^k b_i^(t_i - k) q_i^k, into
monomials of q of the same or lower total degree, which OpenSim's dense basis of order
p = max total degree holds. ``MultivariatePolynomialFunction``'s coefficient order is
read off OpenSim itself (``getTermValues`` at prime arguments, in the worker), not assumed.

Signs: OpenSim's moment arm is -dL/dq; the exported moment-arm functions are -M_i, so
that OpenSim's ``computeMomentArm`` gives -(our dL/dq). For ``exact``-mode polynomials
M_i = dL/dq term by term and the functions equal the length function's derivatives; for
UP and CP they are our separately fitted moment arms (``moment_arms=False`` leaves them
out, and OpenSim then differentiates the length function).
Outside the fitted range OpenSim extrapolates the polynomial; ours refuses.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from ocp.opensim.client import worker
from ocp.opensim.export_policy import (
    ExportTolerance,
    FitAccuracy,
    decide,
    export_table,
    self_check,
)
from ocp.opensim.model import load_osim, resolve_osim
from ocp.polynomials.fit import MusclePolynomial
from ocp.polynomials.sets import PolynomialSet

__all__ = [
    "ExportResult",
    "coordinate_polynomial",
    "export_paths",
    "opensim_kinematics",
    "opensim_path_fitter",
]

Terms = dict[tuple[int, ...], float]


def coordinate_polynomial(
    terms: Sequence[tuple[int, ...]],
    coefficients: np.ndarray,
    q_min: np.ndarray,
    q_max: np.ndarray,
    scale: float = 1.0,
    offset: float = 0.0,
) -> Terms:
    """``offset + scale * sum_t c_t x^t`` with x = 2 (q - q_min)/(q_max - q_min) - 1,
    as a polynomial in q: {exponents: coefficient}.

    Parameters
    ----------
    terms : exponent tuples t (each of length d).
    coefficients : their coefficients c_t.
    q_min, q_max : (d,) the normalisation range.
    scale, offset : the output's de-normalisation.

    Returns
    -------
    dict
        Exponent tuple of q -> coefficient; the polynomial is equal for every q.

    Raises
    ------
    ValueError : q_max <= q_min somewhere, or terms and coefficients differ in length.
    """
    q_min, q_max = np.asarray(q_min, dtype=float), np.asarray(q_max, dtype=float)
    if np.any(q_max <= q_min):
        raise ValueError("q_max: must exceed q_min for every DOF")
    if len(terms) != len(coefficients):
        raise ValueError(f"coefficients: expected {len(terms)}, got {len(coefficients)}")
    a = 2.0 / (q_max - q_min)
    b = -1.0 - a * q_min
    d = len(q_min)
    out: Terms = {(0,) * d: float(offset)}
    for t, c in zip(terms, coefficients, strict=True):
        parts: Terms = {(): scale * float(c)}
        for i, e in enumerate(t):
            grown: Terms = {}
            for exps, v in parts.items():
                for k in range(e + 1):
                    w = math.comb(e, k) * a[i] ** k * b[i] ** (e - k)
                    key = (*exps, k)
                    grown[key] = grown.get(key, 0.0) + v * w
            parts = grown
        for exps, v in parts.items():
            out[exps] = out.get(exps, 0.0) + v
    return out


def _spec(poly: MusclePolynomial, moment_arms: bool) -> dict:
    length = coordinate_polynomial(
        poly.length_terms,
        poly.length_coefficients,
        poly.q_min,
        poly.q_max,
        poly.length_scale,
        poly.length_offset,
    )
    functions = [length]
    if moment_arms:
        for i in range(poly.d):
            functions.append(
                coordinate_polynomial(
                    poly.moment_arm_terms[i],
                    poly.moment_arm_coefficients[i],
                    poly.q_min,
                    poly.q_max,
                    -float(poly.moment_arm_scale[i]),  # OpenSim's sign: -dL/dq
                )
            )
    order = max(1, max(sum(t) for f in functions for t in f))

    def pairs(f: Terms) -> list:
        return [[list(t), v] for t, v in f.items() if v != 0.0]

    return {
        "muscle": poly.name,
        "coordinates": list(poly.dof_names),
        "order": order,
        "length": pairs(length),
        "moment_arms": [pairs(f) for f in functions[1:]] if moment_arms else [],
    }


@dataclass(frozen=True)
class ExportResult:
    """What ``export_paths`` wrote.

    Attributes
    ----------
    path
        The ``.osim`` file: the model with the exported muscles on FunctionBasedPaths.
    table
        One row per muscle (``ocp.opensim.export_policy.COLUMNS``): ``status`` exported or
        kept, ``reason``, the test errors against the tolerance and the self-check
        differences in mm (default pose, worst and median).
    table_path
        The table as CSV.
    """

    path: Path
    table: pd.DataFrame
    table_path: Path

    @property
    def exported(self) -> list[str]:
        """The muscles on FunctionBasedPaths."""
        return list(self.table.muscle[self.table.status == "exported"])

    @property
    def kept(self) -> list[str]:
        """The muscles that keep their GeometryPath."""
        return list(self.table.muscle[self.table.status == "kept"])


def _check_postures(
    polys: Sequence[MusclePolynomial], n: int, seed: int
) -> tuple[list, np.ndarray]:
    """(DOF names, (n, d) uniform postures) over the DOFs of ``polys``, inside every
    muscle's fitted range of each DOF."""
    lo: dict[str, float] = {}
    hi: dict[str, float] = {}
    for p in polys:
        for name, a, b in zip(p.dof_names, p.q_min, p.q_max, strict=True):
            lo[name] = max(lo.get(name, -np.inf), float(a))
            hi[name] = min(hi.get(name, np.inf), float(b))
    names = list(lo)
    low = np.array([lo[k] for k in names])
    high = np.maximum(low, np.array([hi[k] for k in names]))
    return names, np.random.default_rng(seed).uniform(low, high, (n, len(names)))


def _write_csv(table: pd.DataFrame, path: Path) -> None:
    """Write ``table`` to ``path`` through a temporary file renamed into place."""
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        table.to_csv(tmp, index=False)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def export_paths(
    model: str | Path,
    polynomials: PolynomialSet | Sequence[MusclePolynomial],
    output: str | Path,
    moment_arms: bool = True,
    *,
    tolerance: ExportTolerance | None = None,
    accuracy: Mapping[str, FitAccuracy] | None = None,
    force: bool = False,
    check_postures: int = 100,
    seed: int = 0,
    table: str | Path | None = None,
) -> ExportResult:
    """Write ``model`` with each well-fitted muscle on a ``FunctionBasedPath``.

    A muscle is exported only when its fit meets ``tolerance`` on its test postures (eqs.
    E-1, E-2 of ``ocp.opensim.export_policy``) and, once written, its OpenSim length is
    within ``tolerance.check_mm`` of the original model's at the default pose and at
    ``check_postures`` random postures of the fitted DOFs (E-3, measured in the worker with
    the couplers applied). Every other muscle keeps its GeometryPath: a muscle that fails
    the self-check is written again without it. The model is written to a temporary
    file and renamed to ``output`` once checked; the table likewise (CSV).

    Parameters
    ----------
    model : the ``.osim`` file the polynomials were fitted on (or a bundled name).
    polynomials : a ``PolynomialSet`` or muscles; their ``name`` is the path actuator's,
        their ``dof_names`` the coordinates' names.
    output : the ``.osim`` file to write (not ``model`` itself).
    moment_arms : also write the moment-arm functions (-M_i, OpenSim's sign).
    tolerance : the stated tolerance (default ``ExportTolerance()``: 0.5 % of the length
        range, 5 % of max |M| for the worst DOF, 1 mm in the self-check).
    accuracy : test errors by muscle (default: each polynomial's ``info``, recorded by
        ``ocp.polynomials.cache.fit_dataset``); a muscle with none is kept.
    force : export every muscle; the table still says what fails.
    check_postures : random postures of the self-check (uniform in the fitted ranges).
    seed : their seed.
    table : the CSV to write (default: ``output`` with ``_export.csv`` for ``.osim``).

    Returns
    -------
    ExportResult : the model file, the table and the table's file.

    Raises
    ------
    ValueError : ``output`` is ``model``, or a bad tolerance or posture count.
    ModelError : the model file does not exist.
    OpenSimError : a muscle or coordinate is not in the model (OpenSim's message).
    """
    tolerance = tolerance if tolerance is not None else ExportTolerance()
    if check_postures < 0:
        raise ValueError(f"check_postures: must be >= 0, got {check_postures}")
    muscles = polynomials.muscles if isinstance(polynomials, PolynomialSet) else polynomials
    source = resolve_osim(model)
    out = Path(output).resolve()
    if out == Path(source).resolve():
        raise ValueError(f"output: {out} is the model itself; write the export beside it")
    table_path = (
        Path(table).resolve() if table is not None else out.with_name(f"{out.stem}_export.csv")
    )
    structural = load_osim(source).structural_dofs
    decisions = decide(muscles, tolerance, accuracy, force, structural)
    by_name = {p.name: p for p in muscles}
    w = worker()
    tmp = out.with_name(f".{out.stem}.tmp-{os.getpid()}{out.suffix}")
    try:
        while True:  # again without the muscles the self-check kept (each pass has fewer)
            chosen = [d for d in decisions if d.exported]
            specs = [_spec(by_name[d.muscle], moment_arms) for d in chosen]
            w.request("export", model=str(source), output=str(tmp), paths=specs)
            if not chosen:
                break
            polys = [by_name[d.muscle] for d in chosen]
            dofs, q = _check_postures(polys, check_postures, seed)
            arrays_file = str(w.file("check_export"))
            w.request(
                "check_export",
                original=str(source),
                exported=str(tmp),
                muscles=[d.muscle for d in chosen],
                dofs=dofs,
                postures=w.save("check_postures", q=q),
                output=arrays_file,
            )
            arrays = w.load(arrays_file)
            if not self_check(chosen, arrays["original"], arrays["exported"]):
                break
        os.replace(tmp, out)
    finally:
        tmp.unlink(missing_ok=True)
    frame = export_table(decisions, tolerance)
    _write_csv(frame, table_path)
    return ExportResult(out, frame, table_path)


def opensim_kinematics(
    model: str | Path, muscles: Sequence[str], dof_names: Sequence[str], q: np.ndarray
) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Lengths and moment arms of ``muscles`` as OpenSim computes them on a whole model.

    Parameters
    ----------
    model : an ``.osim`` file (e.g. one written by ``export_paths``).
    muscles : path actuator names.
    dof_names : the coordinates q sets (the others keep their defaults; couplers apply).
    q : (N, len(dof_names)) coordinate values.

    Returns
    -------
    (lengths (N, n_muscles), moment_arms (N, n_muscles, n_dofs), path classes)
        ``moment_arms`` are -``computeMomentArm`` (dL/dq, the toolkit's sign).
    """
    w = worker()
    out = str(w.file("lengths"))
    reply = w.request(
        "lengths",
        model=str(resolve_osim(model)),
        muscles=list(muscles),
        dofs=list(dof_names),
        postures=w.save("postures", q=np.atleast_2d(np.asarray(q, dtype=float))),
        output=out,
    )
    arrays = w.load(out)
    return arrays["lengths"], -arrays["moment_arms"], reply["path_classes"]


def opensim_path_fitter(
    model: str | Path,
    muscle: str,
    dof_names: Sequence[str],
    held: dict[str, float],
    q_train: np.ndarray,
    q_test: np.ndarray,
    order: int,
) -> dict:
    """Fit one muscle's path with OpenSim's ``PolynomialPathFitter`` (4.6), in the worker.

    It runs on the worker's reduced model (the muscle alone, the joints of held
    coordinates welded), trains on exactly ``q_train`` (one sample per frame, sampling
    bounds +-1e-9 deg), with the polynomial order fixed to ``order`` and one thread; its
    length function and that function's derivatives are evaluated at ``q_test``.

    Parameters
    ----------
    model : an ``.osim`` file or a bundled name.
    muscle : the path actuator.
    dof_names : the coordinates ``q_train``/``q_test`` set (N, len(dof_names)).
    held : values of the model's other DOFs.
    q_train, q_test : training and test postures.
    order : the polynomial order, 1..9 (OpenSim's maximum).

    Returns
    -------
    dict
        ``lengths`` (M,), ``moment_arms`` (M, n_dofs) (dL/dq, our sign), ``terms`` (its
        dense coefficient count), ``coordinates`` (the function's arguments),
        ``fit_seconds`` (``run()``, which includes OpenSim's own sampling of lengths and
        moment arms) and ``evaluation_us`` (``calcValue`` from Python in the worker).

    Raises
    ------
    ValueError
        ``order`` outside 1..9.
    OpenSimError
        The fitter failed.
    """
    if not 1 <= int(order) <= 9:
        raise ValueError(f"order: {order}; allowed: 1..9 (OpenSim's PolynomialPathFitter)")
    w = worker()
    out = str(w.file("ppf"))
    reply = w.request(
        "fit_opensim_paths",
        model=str(resolve_osim(model)),
        muscle=muscle,
        dofs=list(dof_names),
        held={k: float(v) for k, v in held.items()},
        postures=w.save(
            "ppf_postures",
            train=np.asarray(q_train, dtype=float),
            test=np.asarray(q_test, dtype=float),
        ),
        output=out,
        order=int(order),
    )
    arrays = w.load(out)
    return {**reply, "lengths": arrays["lengths"], "moment_arms": arrays["moment_arms"]}
