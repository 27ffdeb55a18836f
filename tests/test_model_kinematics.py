"""The model layer: loading, names, tables, exact kinematics against finite differences."""

import numpy as np
import pytest

from ocp.model import ModelError, load_model
from ocp.parameters import derive_muscle_table, k_star, muscle_table_path, seed_muscle_name


def test_myohand_has_23_dofs_39_muscles_and_8_cdofs(model):
    assert model.n_dofs == 23 and model.n_muscles == 39
    assert model.controlled_dofs == [
        "pro_sup_r",
        "flexion_r",
        "cmc_flexion_r",
        "cmc_abduction_r",
        "mcp2_flexion_r",
        "mcp3_flexion_r",
        "mcp4_flexion_r",
        "mcp5_flexion_r",
    ]
    assert np.all(model.dof_range[:, 0] <= model.neutral_posture)
    assert np.all(model.neutral_posture <= model.dof_range[:, 1])


def test_every_load_is_its_own_copy_of_the_compiled_model(model):
    """``load_model`` compiles a myo_sim model once per process; each call gets a copy equal
    to a fresh compile, and changing one copy (as ``joint_damping_scale`` does) changes no
    other."""
    import mujoco
    import myo_sim

    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(lambda message: None)  # no MUJOCO_LOG.TXT
    try:
        with pytest.warns(UserWarning, match="empty prefix"):
            fresh = myo_sim.load_model("myohand_r")
    finally:
        mujoco.set_mju_user_warning(previous)
    first, second = load_model("myohand_r"), load_model("myohand_r")
    assert first.mj_model is not second.mj_model is not model.mj_model
    for name in ("dof_damping", "jnt_range", "actuator_gainprm", "tendon_lengthspring", "qpos0"):
        np.testing.assert_array_equal(getattr(first.mj_model, name), getattr(fresh, name))
    assert first.load_warnings == second.load_warnings
    first.mj_model.dof_damping[:] *= 0.1
    np.testing.assert_array_equal(second.mj_model.dof_damping, fresh.dof_damping)
    np.testing.assert_array_equal(load_model("myohand_r").mj_model.dof_damping, fresh.dof_damping)


def test_seed_names_map_as_spec_says():
    assert seed_muscle_name("ECRL_r") == "ECR_LO"
    assert seed_muscle_name("EDC3_r") == "ED3"
    assert seed_muscle_name("EIP_r") == "EIND"
    assert seed_muscle_name("FDP2_r") == "FDP2"
    assert seed_muscle_name("RI2_r") == ""


def test_k_star_table_matches_seed(model):
    np.testing.assert_allclose(k_star(model)[:2], [0.7071, 0.7071])
    assert k_star(model, ["mcp3_flexion_r"])[0] == pytest.approx(0.0933)


@pytest.mark.parametrize(
    "call, field",
    [
        (lambda m: load_model("myohand_x"), "model"),
        (lambda m: m.dof_index(["wrist_flexion"]), "dof"),
        (lambda m: m.muscle_index(["FCRX_r"]), "muscle"),
        (lambda m: load_model("myohand_r", controlled_dofs=[]), "controlled_dofs"),
    ],
)
def test_unknown_names_give_one_line_errors(model, call, field):
    with pytest.raises(ModelError) as err:
        call(model)
    message = str(err.value)
    assert message.startswith(field) and "\n" not in message


def test_posture_out_of_range_names_the_dof(model):
    q = model.neutral_posture.copy()
    q[model.dof_index(["flexion_r"])[0]] = 2.0
    with pytest.raises(ModelError, match="flexion_r"):
        model.check_posture(q)
    q[0] = np.nan
    with pytest.raises(ModelError, match="NaN"):
        model.check_posture(q)


def test_moment_arms_equal_finite_differences_of_lengths(model, kinematics):
    rng = np.random.default_rng(1)
    h = 1e-6
    for _ in range(3):
        q = model.dof_range[:, 0] + 0.1 * model.range_of_motion
        q = q + 0.8 * model.range_of_motion * rng.random(model.n_dofs)
        _, moment_arms = kinematics.at(q)
        fd = np.empty_like(moment_arms)
        for i in range(model.n_dofs):
            step = np.zeros(model.n_dofs)
            step[i] = h
            fd[:, i] = (kinematics.at(q + step)[0] - kinematics.at(q - step)[0]) / (2 * h)
        np.testing.assert_allclose(moment_arms, fd, atol=1e-8)


def test_batch_equals_single_posture(model, kinematics):
    q = np.vstack([model.neutral_posture, model.dof_range.mean(axis=1)])
    lengths, moment_arms = kinematics.evaluate(q)
    single_l, single_m = kinematics.at(q[1])
    np.testing.assert_array_equal(lengths[1], single_l)
    np.testing.assert_array_equal(moment_arms[1], single_m)


def test_wrist_flexor_shortens_with_flexion(model, kinematics):
    _, moment_arms = kinematics.at(model.neutral_posture)
    flexion = model.dof_index(["flexion_r"])[0]
    for name in ("FCR_r", "FCU_r"):
        assert moment_arms[model.muscle_index([name])[0], flexion] < -1e-3
    for name in ("ECRL_r", "ECU_r"):
        assert moment_arms[model.muscle_index([name])[0], flexion] > 1e-3


def test_shipped_muscle_table_follows_the_documented_rule(model, params):
    derived = derive_muscle_table(model, n_samples=2000).set_index("muscle")
    shipped = __import__("pandas").read_csv(muscle_table_path(model)).set_index("muscle")
    np.testing.assert_allclose(shipped.f_max_n, derived.f_max_n)
    # fewer samples find a range inside the shipped one, never outside it
    assert np.all(derived.l_min_m >= shipped.l_min_m - 1e-6)
    assert np.all(derived.l_max_m <= shipped.l_max_m + 1e-6)
    assert np.all((params.l_pass >= params.l_min) & (params.l_pass <= params.l_max))
    assert np.all(params.f_pass < params.f_max)


def test_pronated_variant_starts_where_the_pronators_pull(model, kinematics):
    from ocp.movements import build_movement

    _, moment_arms = kinematics.at(model.neutral_posture)
    rotation = model.dof_index(["pro_sup_r"])[0]
    pronators = model.muscle_index(["PT_r", "PQ_r"])
    assert np.all(moment_arms[pronators, rotation] < 0)  # tau = -M F > 0: towards +
    start = build_movement(model, "grasp", "pronated").q[0, rotation]
    assert start > 0.8 * model.dof_range[rotation, 1]


def test_polynomial_provider_is_the_compiled_set(model, small_polynomial_set, monkeypatch):
    """``kinematics_provider(model, "polynomial")`` gives the compiled evaluator of the
    cached set, equal to its numpy evaluation."""
    import ocp.kinematics_source
    from ocp.kinematics_source import kinematics_provider

    monkeypatch.setattr(
        ocp.kinematics_source, "cached_polynomial_set", lambda model, mode: small_polynomial_set
    )
    provider = kinematics_provider(model, "polynomial")
    assert type(provider).__name__ == "CompiledPolynomialSet"
    rng = np.random.default_rng(1)
    lo, hi = small_polynomial_set.q_min, small_polynomial_set.q_max
    q = lo + (hi - lo) * rng.random((5, len(lo)))
    for got, want in zip(provider.evaluate(q), small_polynomial_set.evaluate(q), strict=True):
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
