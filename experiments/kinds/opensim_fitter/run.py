"""The ``opensim_fitter`` kind: OpenSim's ``PolynomialPathFitter`` beside our fitter on the
same samples (issue 15 item 3, docs/opensim.md).

For each muscle, the OpenSim source samples its lengths and dL/dq on a full grid
(``grid_points`` per DOF) of the named DOFs, every other DOF held at neutral, and tests at
the grid's cell midpoints (``ocp.polynomials.sampling``). OpenSim's fitter
(``ocp.opensim.opensim_path_fitter``: the worker's reduced model, exactly the training
postures, fixed order, one thread) and ours (``fit_dataset``) fit the same training
postures; both are scored on the same test postures with our scales (length: % of the
fitted length range; moment arms: worst DOF's RMSE in % of its max |M|). Timings:
OpenSim's ``run()`` (which samples lengths and ``computeMomentArm`` itself) against our
fit of already-sampled data, and one posture's evaluation from Python (OpenSim's
``MultivariatePolynomialFunction.calcValue`` in the worker; our compiled one-muscle set's
``evaluate_one``, lengths and moment arms).
"""

from __future__ import annotations

import time

import numpy as np
import pandas as pd

from experiments.core.context import RunContext
from experiments.kinds.opensim_fitter.config import Config, check_grid_dofs
from experiments.kinds.opensim_fitter.report import report
from ocp.opensim import OpenSimKinematics, load_osim, opensim_path_fitter
from ocp.polynomials.cache import fit_dataset
from ocp.polynomials.codegen import compile_set
from ocp.polynomials.evaluation import accuracy_row
from ocp.polynomials.sampling import SamplingConfig
from ocp.polynomials.sets import PolynomialSet
from ocp.polynomials.whole_model import sample_muscles

__all__ = ["Config", "report", "run"]


def _our_evaluation_us(poly, ds, repeats: int = 5) -> float:
    """Best-of-``repeats`` mean µs of one compiled ``evaluate_one`` over the test postures."""
    pset = PolynomialSet.from_muscles([poly], ds.dof_names, ds.q_min, ds.q_max)
    compiled = compile_set(pset)
    q = [np.ascontiguousarray(x) for x in ds.q_test]
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        for x in q:
            compiled.evaluate_one(x)
        best = min(best, (time.perf_counter() - t0) / len(q) * 1e6)
    return float(best)


def run(config: Config, ctx: RunContext) -> None:
    """Fit every muscle with OpenSim's fitter at each order and with each of our fits;
    write the ``comparison`` table (one row per muscle x fitter) and its report."""
    everything = load_osim(config.model).dof_names
    rows = []
    for muscle, dofs in config.muscles.items():
        check_grid_dofs(muscle, dofs, everything)
        model = load_osim(config.model, [d for d in everything if d not in dofs], [muscle])
        sampling = SamplingConfig(grid_points=config.grid_points, max_grid_size=10**6)
        with ctx.stage(f"sample {muscle}"):
            t0 = time.perf_counter()
            ds = sample_muscles(model, sampling, None, True, OpenSimKinematics(model))[0]
            sample_seconds = time.perf_counter() - t0
        base = {"muscle": muscle, "n_dofs": ds.d, "n_fit": len(ds.q_fit), "n_test": len(ds.q_test)}
        scale = None
        for fit in config.ours:
            with ctx.stage(f"ours {muscle}"):
                poly = fit_dataset(ds, fit.mode, fit.max_power_length, fit.max_power_moment_arm)
                row = accuracy_row(ds, poly, fit.mode)
                scale = scale or (poly.length_scale, np.asarray(poly.moment_arm_scale))
                rows.append(
                    {
                        **base,
                        "fitter": "ours",
                        "method": f"{fit.mode} {fit.max_power_length}/{fit.max_power_moment_arm}",
                        "terms": f"{row['terms_length']}/{row['terms_moment_arm']}"
                        if fit.mode != "exact"
                        else str(row["terms_length"]),
                        "rmse_length_test_pct": row["rmse_length_test_pct"],
                        "rmse_moment_arm_worst_dof_test_pct": row[
                            "rmse_moment_arm_worst_dof_test_pct"
                        ],
                        "fit_seconds": row["fit_seconds"],
                        "sample_seconds": sample_seconds,
                        "evaluation_us": _our_evaluation_us(poly, ds),
                    }
                )
        for order in config.opensim_orders:
            with ctx.stage(f"opensim {muscle} order {order}"):
                res = opensim_path_fitter(
                    config.model, muscle, ds.dof_names, model.held, ds.q_fit, ds.q_test, order
                )
            el = (res["lengths"] - ds.length_test) / scale[0]
            em = (res["moment_arms"] - ds.moment_arms_test) / scale[1]
            rows.append(
                {
                    **base,
                    "fitter": "opensim",
                    "method": f"PolynomialPathFitter order {order} "
                    f"({' '.join(res['coordinates'])})",
                    "terms": str(res["terms"]),
                    "rmse_length_test_pct": 100.0 * float(np.sqrt(np.mean(el**2))),
                    "rmse_moment_arm_worst_dof_test_pct": 100.0
                    * float(np.sqrt(np.mean(em**2, axis=0)).max()),
                    "fit_seconds": res["fit_seconds"],
                    "sample_seconds": np.nan,
                    "evaluation_us": res["evaluation_us"],
                }
            )
            ctx.log(f"[{config.name}] {muscle} OpenSim order {order}: {rows[-1]}")
    table = pd.DataFrame(rows)
    ctx.write_table("comparison", table, timing=["fit_seconds", "sample_seconds", "evaluation_us"])
    report(config, {"comparison": table}, ctx)
