"""What a muscle spans is decided once (issue 23, item 12): the muscle table and the
polynomials call the same ``ocp.spans.spanned_dofs`` and so agree, muscle by muscle."""

from __future__ import annotations

import numpy as np
from probe_mjcf import write_probe

import ocp.parameters
import ocp.polynomials.sampling
import ocp.spans
from ocp.kinematics import ExactKinematics
from ocp.model import load_model
from ocp.parameters import derive_muscle_table
from ocp.polynomials.sampling import KinematicsSampler, SamplingConfig


def test_one_function_decides_what_a_muscle_spans():
    assert ocp.parameters.spanned_dofs is ocp.spans.spanned_dofs
    assert ocp.polynomials.sampling.spanned_dofs is ocp.spans.spanned_dofs


def _table_spans(model) -> np.ndarray:
    table = derive_muscle_table(model, n_samples=200).set_index("muscle")
    return np.array(
        [
            [d in table.loc[m, "spanned_dofs"].split() for d in model.dof_names]
            for m in model.muscle_names
        ]
    )


def test_the_muscle_table_and_the_polynomials_agree_on_spans(tmp_path):
    probe = load_model(str(write_probe(tmp_path / "m.xml", 3)))
    for model in (probe, load_model("myoelbow")):
        sampler = KinematicsSampler(model, ExactKinematics(model).evaluate, SamplingConfig(), None)
        np.testing.assert_array_equal(_table_spans(model), sampler.spans())
    # the probe's muscles: m_flex and m_third cross the elbow only, m_ext elbow and wrist
    np.testing.assert_array_equal(_table_spans(probe), [[True, False], [True, True], [True, False]])
