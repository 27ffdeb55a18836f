"""How the decoder degrades with the subject, and where its deviation comes from.

On the synthetic subject (``ocp.emg.synthetic``): ``subject_point`` generates the subject's
recordings of the given movements, processes them, fits the decoder on the training
repetitions (``solvers.emg_regression.fit_decoder``) and decodes, simulates and scores the
held-out ones (``ocp.emg.decoding.evaluate``, ``deviation_medians``). ``subject_sweep``
does so with one subject parameter changed at a time (motor noise, crosstalk, delay, ...).
``decoder_floor`` removes one stage of the chain per row: the CMEs themselves in the forward
check, the CMEs through their PCA only, an ideal subject (``IDEAL_SUBJECT``: no noise,
crosstalk, delay, jitter, gain, drift, offset or drop-outs; the EMG carrier and the muscles
no electrode records remain), the subject as given.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np
import pandas as pd

from ocp.dynamics import MuscleDrivenSimulator
from ocp.emg.decoding import (
    RECRUITED,
    MovementCase,
    deviation_medians,
    dof_deviation,
    dof_kinds,
    error_pct_peak,
    evaluate,
    make_dataset,
    split_pairs,
    synthetic_recordings,
)
from ocp.emg.processing import ProcessingConfig
from ocp.emg.synthetic import SubjectConfig, VirtualSubject
from ocp.model import MusculoskeletalModel
from problems.emg_decoder import fit_pca
from solvers.emg_regression import RegressionSettings, fit_decoder

__all__ = ["IDEAL_SUBJECT", "DecodingSetup", "decoder_floor", "subject_point", "subject_sweep"]

#: the subject parameters that are zero for an ideal subject
IDEAL_SUBJECT = dict.fromkeys(
    [
        "delay_s",
        "timing_jitter_s",
        "gain_sd",
        "drift_sd",
        "crosstalk",
        "motor_noise",
        "sensor_noise_mv",
        "offset_mv",
        "dropout_probability",
    ],
    0.0,
)


@dataclass(frozen=True)
class DecodingSetup:
    """What every synthetic-subject point shares: model, forward step, movements, decoder
    settings and the split.

    Attributes
    ----------
    model : MusculoskeletalModel
        The model.
    simulator : MuscleDrivenSimulator
        Forward simulation of the decoded excitations.
    cases : mapping of str to MovementCase
        The movements and their CMEs.
    peak : numpy.ndarray
        Each muscle's peak CME over the movement set (n_muscles,).
    processing : ProcessingConfig
        The EMG processing chain.
    regression : RegressionSettings
        PCA and regression settings.
    test : tuple of int
        The held-out repetitions (1-based).
    """

    model: MusculoskeletalModel
    simulator: MuscleDrivenSimulator
    cases: Mapping[str, MovementCase]
    peak: np.ndarray
    processing: ProcessingConfig
    regression: RegressionSettings
    test: tuple[int, ...]


def subject_point(subject: SubjectConfig, setup: DecodingSetup) -> dict:
    """Generate a subject, fit on its train repetitions, decode and simulate the test ones.

    Parameters
    ----------
    subject : SubjectConfig
        The synthetic subject.
    setup : DecodingSetup
        Model, forward step, movements, processing, regression and split.

    Returns
    -------
    dict
        The ``deviation_medians`` over the test repetitions, n_emg_pcs, n_cme_pcs, status
        (of the regression), test_repetitions (pairs evaluated) and movements.
    """
    s = setup
    virtual = VirtualSubject.create(subject, s.model.muscle_names)
    data = make_dataset(synthetic_recordings(virtual, s.cases), s.cases, s.processing)
    train, held = split_pairs(sorted(data.emg), s.test)
    excitation = {k: c.excitation for k, c in s.cases.items()}
    problem, decoder, result = fit_decoder(data.emg, excitation, train, s.regression)
    track, recon, _ = evaluate(
        s.model, s.simulator, decoder, s.cases, data, held, s.peak, lambda k, r: {}
    )
    return {
        **deviation_medians(track, recon),
        "n_emg_pcs": problem.emg.n_components,
        "n_cme_pcs": problem.cme.n_components,
        "status": result.status,
        "test_repetitions": len(held),
        "movements": len(s.cases),
    }


def subject_sweep(
    subject: SubjectConfig, points: Iterable[tuple[str, float]], setup: DecodingSetup
) -> pd.DataFrame:
    """``subject_point`` with one subject parameter changed per point, the others kept.

    Parameters
    ----------
    subject : SubjectConfig
        The subject the points start from.
    points : iterable of (str, float)
        (parameter of ``SubjectConfig``, value) per point.
    setup : DecodingSetup
        As for ``subject_point``.

    Returns
    -------
    pandas.DataFrame
        One row per point: parameter, value and the ``subject_point`` columns.

    Raises
    ------
    pydantic.ValidationError
        A value outside the parameter's bounds in ``SubjectConfig``.
    """
    rows = []
    for parameter, value in points:
        changed = SubjectConfig.model_validate({**subject.model_dump(), parameter: value})
        rows.append({"parameter": parameter, "value": value, **subject_point(changed, setup)})
    return pd.DataFrame(rows)


def decoder_floor(subject: SubjectConfig, setup: DecodingSetup) -> pd.DataFrame:
    """Where the deviation comes from: one more stage of the decoding chain per row.

    Parameters
    ----------
    subject : SubjectConfig
        The subject as configured (the last row; the ideal subject is it with
        ``IDEAL_SUBJECT``).
    setup : DecodingSetup
        As for ``subject_point``.

    Returns
    -------
    pandas.DataFrame
        Rows case = "CMEs (no decoding)" (the CMEs' own forward check), "CMEs through their
        PCA" (reconstructed from the PCA at ``regression.variance``, clipped to [0, 1],
        simulated), "ideal subject", "configured subject"; the ``deviation_medians``
        columns, n_cme_pcs and, for the subjects, the ``subject_point`` columns.
    """
    s = setup
    cme = np.vstack([case.excitation for case in s.cases.values()])
    basis = fit_pca(cme, s.regression.variance, "cme")
    rows = []
    for label, through_pca in (("CMEs (no decoding)", False), ("CMEs through their PCA", True)):
        track, errors = [], []
        for case in s.cases.values():
            u = case.excitation
            if through_pca:
                u = np.clip(basis.reconstruct(basis.scores(u)), 0.0, 1.0)
                q = s.simulator.simulate(u, case.desired, u[0]).q
            else:
                q = case.q_cme
            dev = np.nanmean(dof_deviation(s.model, q, case.desired.q), 0)
            _, kinds = dof_kinds(s.model, case.desired)
            track.append(pd.DataFrame({"dof_kind": kinds, "deviation_pct_rom": dev}))
            errors.append(
                pd.DataFrame(
                    {
                        "recruited": s.peak >= RECRUITED,
                        "error_pct_peak": error_pct_peak(u, case.excitation, s.peak),
                    }
                )
            )
        rows.append(
            {"case": label, **deviation_medians(track, errors), "n_cme_pcs": basis.n_components}
        )
    ideal = subject.model_copy(update=IDEAL_SUBJECT)
    for label, which in (("ideal subject", ideal), ("configured subject", subject)):
        rows.append({"case": label, **subject_point(which, s)})
    return pd.DataFrame(rows)
