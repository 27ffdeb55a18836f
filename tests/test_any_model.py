"""Any muscle model: myoarm_r, myoelbow, an MJCF path, user tables, the K* rule, held DOFs."""

import mujoco
import numpy as np
import pandas as pd
import pytest

from ocp.dynamics import MuscleDrivenSimulator, lock_held
from ocp.kinematics import ExactKinematics
from ocp.model import DATA_DIR, ModelError, load_model
from ocp.movements import Trajectory, build_movement
from ocp.parameters import (
    K_STAR_RULE_C,
    K_STAR_RULE_POINTS,
    calibrate_k_star_rule,
    k_star,
    k_star_table,
    load_muscle_parameters,
)


@pytest.fixture(scope="module")
def arm():
    return load_model("myoarm_r")


@pytest.fixture(scope="module")
def elbow():
    return load_model("myoelbow")


SHOULDER_AND_ELBOW = 15  # 14 shoulder DOFs (10 of them coupled to shoulder_elv/elv_angle) + elbow


def test_myoarm_r_loads_with_the_hand_cdofs_and_the_arm_held(arm):
    assert arm.n_dofs == 38 and arm.n_muscles == 63
    assert {"SUP", "BIClong", "BICshort", "BRD"} <= set(arm.muscle_names)
    assert arm.controlled_dofs == [
        "pro_sup_r",
        "flexion_r",
        "cmc_flexion",
        "cmc_abduction",
        "mcp2_flexion_r",
        "mcp3_flexion_r",
        "mcp4_flexion_r",
        "mcp5_flexion_r",
    ]
    assert len(arm.held_dofs) == SHOULDER_AND_ELBOW
    assert "elbow_flexion_r" in arm.held_dofs and "shoulder_elv_r" in arm.held_dofs
    assert not set(arm.held_dofs) & set(arm.controlled_dofs)
    assert len(arm.couplings) == 11  # the shoulder rhythm: joint equalities of myo-sim
    np.testing.assert_array_equal(arm.held_posture, arm.neutral_posture)


def test_myoarm_r_muscle_table_carries_the_seed_forearm_muscles(arm):
    table = pd.read_csv(DATA_DIR / "muscles_myoarm_r.csv").set_index("muscle")
    assert table.loc["SUP", "seed_name"] == "SUP" and table.loc["BIClong", "seed_name"] == "BIC_LO"
    assert table.loc["BICshort", "seed_name"] == "BIC_SH"
    params = load_muscle_parameters(arm)
    np.testing.assert_allclose(params.f_max, arm.f_max, rtol=1e-5)
    assert np.all(params.l_min < params.l_pass) and np.all(params.l_pass <= params.l_max)


def test_myoarm_r_k_star_is_the_seed_value_on_seed_dofs_and_the_rule_elsewhere(arm):
    table = k_star_table(arm).set_index("dof")
    assert set(table["source"]) == {"seed table 3-2", "rule"}
    assert (table["source"] == "seed table 3-2").sum() == 18
    assert table.loc["pro_sup_r", "k_star_nm_per_rad"] == pytest.approx(0.7071)
    assert table.loc["cmc_flexion", "k_star_nm_per_rad"] == pytest.approx(0.0746)
    rule = table[table["source"] == "rule"]
    np.testing.assert_allclose(rule["k_star_nm_per_rad"], K_STAR_RULE_C * rule["rule_sum_nm"])
    assert table.loc["elbow_flexion_r", "source"] == "rule"
    assert table.loc["elbow_flexion_r", "role"] == "held"
    assert table.loc["elbow_flexion_r", "k_star_nm_per_rad"] > 0.7071  # more, bigger muscles
    np.testing.assert_allclose(k_star(arm), table.loc[arm.controlled_dofs, "k_star_nm_per_rad"])


def test_held_dofs_stay_locked_in_the_forward_simulation_even_when_others_are_free(arm):
    params = load_muscle_parameters(arm)
    time = np.arange(6) * 0.01
    q = np.tile(arm.neutral_posture, (6, 1))
    q[:, arm.dof_index(["elbow_flexion_r"])] = 0.3  # a desired value a held DOF ignores
    desired = lock_held(arm, Trajectory("rest", time, q, 0 * q, 0 * q, ()))
    held = arm.held_index
    np.testing.assert_array_equal(desired.q[:, held], np.tile(arm.held_posture[held], (6, 1)))
    sim = MuscleDrivenSimulator(arm, params, "free")
    out = sim.simulate(np.zeros((6, arm.n_muscles)), desired, np.zeros(arm.n_muscles))
    np.testing.assert_array_equal(out.q[:, held], desired.q[:, held])
    np.testing.assert_array_equal(out.qdot[:, held], 0.0)
    others = np.setdiff1d(np.arange(arm.n_dofs), held)
    assert np.abs(out.q[-1, others] - desired.q[-1, others]).max() > 1e-6  # they do move


def test_a_movement_of_a_held_dof_is_refused(arm):
    time = np.arange(3) * 0.01
    q = np.tile(arm.neutral_posture, (3, 1))
    moving = Trajectory("elbow", time, q, 0 * q, 0 * q, ("elbow_flexion_r",))
    with pytest.raises(ValueError, match="^held_dofs: DOF 'elbow_flexion_r' is held"):
        lock_held(arm, moving)


def test_library_movements_in_myohand_names_resolve_on_myoarm_r(arm):
    grasp = build_movement(arm, "grasp")
    assert "cmc_flexion" in grasp.moving_dofs and "cmc_flexion_r" not in grasp.moving_dofs
    j = arm.dof_index(["cmc_flexion_r"])[0]
    assert arm.dof_names[j] == "cmc_flexion"
    assert np.ptp(grasp.q[:, j]) > 1.0


def test_roles_conflict_and_coupled_dofs_give_one_line_errors():
    with pytest.raises(ModelError, match="^held_dofs: DOF 'flexion_r' is also controlled"):
        load_model("myohand_r", controlled_dofs=["flexion_r"], held_dofs=["flexion_r"])
    held_wrist = load_model("myohand_r", held_dofs=["flexion_r"])  # leaves the default cDOFs
    assert "flexion_r" not in held_wrist.controlled_dofs and len(held_wrist.controlled_dofs) == 7
    with pytest.raises(ModelError, match="^controlled_dofs: DOF 'unrotscap_r3_r' follows"):
        load_model("myoarm_r", controlled_dofs=["unrotscap_r3_r"], held_dofs=[])
    with pytest.raises(ModelError, match="^held_posture: unknown posture 'sitting'"):
        load_model("myohand_r", held_posture="sitting")


def test_a_named_held_posture_locks_there():
    arm = load_model("myoarm_r", held_posture={"elbow_flexion_r": 1.5708})
    j = arm.dof_index(["elbow_flexion_r"])[0]
    assert arm.held_posture[j] == pytest.approx(1.5708)
    assert arm.neutral_posture[j] == 0.0
    with pytest.raises(ModelError, match="^held_posture: DOF 'flexion_r' is not held"):
        load_model("myoarm_r", held_posture={"flexion_r": 0.1})
    with pytest.raises(ModelError, match="^held_posture: DOF 'elbow_flexion_r' = 5 is outside"):
        load_model("myoarm_r", held_posture={"elbow_flexion_r": 5.0})


def test_myoelbow_has_k_star_for_every_dof_by_the_rule(elbow):
    assert elbow.dof_names == ["r_elbow_flex"] and elbow.n_muscles == 6
    assert elbow.controlled_dofs == ["r_elbow_flex"] and elbow.held_dofs == []
    table = k_star_table(elbow)
    assert list(table["source"]) == ["rule"]
    value = k_star(elbow)
    assert value.shape == (1,) and np.all(np.isfinite(value)) and value[0] > 0
    assert k_star(elbow, ["r_elbow_flex"])[0] == pytest.approx(value[0])


def test_the_k_star_rule_sum_matches_finite_differences_of_lengths(elbow):
    """S = sum_i Fmax_i max_q |dL_i/dq|, with dL/dq by central differences of MuJoCo's
    lengths (not its moment arms)."""
    kin = ExactKinematics(elbow)
    grid = np.linspace(*elbow.dof_range[0], K_STAR_RULE_POINTS)
    h = 1e-6
    plus, _ = kin.evaluate(grid[:, None] + h)
    minus, _ = kin.evaluate(grid[:, None] - h)
    dl_dq = (plus - minus) / (2 * h)
    expected = float(elbow.f_max @ np.abs(dl_dq).max(axis=0))
    got = k_star_table(elbow)["rule_sum_nm"].iloc[0]
    assert got == pytest.approx(expected, rel=1e-5)
    assert k_star(elbow)[0] == pytest.approx(K_STAR_RULE_C * expected, rel=1e-5)


def test_the_rule_constant_is_calibrated_on_myohand(model):
    assert calibrate_k_star_rule(model) == pytest.approx(K_STAR_RULE_C, rel=1e-3)
    table = k_star_table(model)
    assert (table["source"] == "seed table 3-2").sum() == 18
    assert set(table.loc[table["source"] == "rule", "dof"]) == {
        "deviation_r",
        "mcp2_abduction_r",
        "mcp3_abduction_r",
        "mcp4_abduction_r",
        "mcp5_abduction_r",
    }


def test_the_derived_myohand_dof_table_equals_the_shipped_one(model):
    shipped = pd.read_csv(DATA_DIR / "dofs_myohand_r.csv").set_index("dof")
    derived = model.dofs.set_index("dof").loc[shipped.index]
    np.testing.assert_allclose(derived["k_star_nm_per_rad"], shipped["k_star_nm_per_rad"])
    assert (derived["controlled"] == shipped["controlled"]).all()
    assert (derived["seed_name"].fillna("") == shipped["seed_name"].fillna("")).all()
    assert not derived["held"].any()


def test_an_mjcf_path_loads_like_its_name(elbow):
    import myo_sim

    by_path = load_model(str(myo_sim.get_xml_path("myoelbow")))
    assert by_path.dof_names == elbow.dof_names and by_path.muscle_names == elbow.muscle_names
    assert k_star(by_path)[0] == pytest.approx(k_star(elbow)[0])


def test_user_csvs_override_the_dof_and_muscle_tables(elbow, tmp_path):
    dofs = tmp_path / "dofs.csv"
    pd.DataFrame({"dof": ["r_elbow_flex"], "k_star_nm_per_rad": [3.0]}).to_csv(dofs, index=False)
    model = load_model("myoelbow", dof_table_path=dofs)
    assert k_star(model)[0] == 3.0
    assert k_star_table(model)["source"].iloc[0] == "table"
    bad = tmp_path / "bad.csv"
    pd.DataFrame({"dof": ["r_shoulder"], "k_star_nm_per_rad": [1.0]}).to_csv(bad, index=False)
    with pytest.raises(ModelError, match="unknown dof 'r_shoulder'"):
        load_model("myoelbow", dof_table_path=bad)
    with pytest.raises(ModelError, match="^dof_table: no such file"):
        load_model("myoelbow", dof_table_path=tmp_path / "none.csv")
    from ocp.parameters import derive_muscle_table

    muscles = derive_muscle_table(elbow, n_samples=200)
    muscles["f_max_n"] *= 2
    path = tmp_path / "muscles.csv"
    muscles.to_csv(path, index=False)
    np.testing.assert_allclose(load_muscle_parameters(elbow, path).f_max, 2 * elbow.f_max)


def test_myo_sim_names_include_the_composed_models():
    from ocp.model import myo_sim_model_names

    names = myo_sim_model_names()
    assert {"myohand_r", "myoarm_r", "myoelbow"} <= set(names)
    with pytest.raises(ModelError, match="^model: unknown model 'myoarm_x'"):
        load_model("myoarm_x")


def test_the_equality_constraints_hold_at_the_neutral_posture(arm):
    d = mujoco.MjData(arm.mj_model)
    d.qpos[:] = arm.neutral_posture
    mujoco.mj_forward(arm.mj_model, d)
    eq_rows = d.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY
    np.testing.assert_allclose(d.efc_pos[eq_rows], 0.0, atol=1e-12)


def test_every_library_movement_builds_on_myoarm_r_with_the_arm_held(arm):
    from ocp.movements import library_movements

    for key in library_movements():
        name, variant = key.split("/")
        desired = lock_held(arm, build_movement(arm, name, variant))
        arm.check_posture(desired.q, field_name=key)
        assert set(desired.moving_dofs) <= set(arm.dof_names)


def test_the_synthetic_emg_channels_find_myoarm_r_muscles(arm):
    from ocp.emg.synthetic import SubjectConfig, VirtualSubject

    subject = VirtualSubject.create(SubjectConfig(), arm.muscle_names)
    row, column = subject.mapping.channels.index("FCU"), arm.muscle_names.index("FCU")
    assert subject.sources[row, column] == 1.0  # channel FCU <- FCU (FCU_r on MyoHand)
    assert (subject.sources.sum(axis=1) > 0).sum() == 15  # all but BIC (no source, as on MyoHand)


@pytest.mark.parametrize(
    "module", ["movement_cmes", "static_postures", "emg_control", "polynomials"]
)
def test_every_kind_with_a_model_takes_the_dof_roles(module):
    import importlib

    from experiments.fields.model import load_configured_model

    config_class = importlib.import_module(f"experiments.kinds.{module}.config").Config
    fields = config_class.model_fields
    for name in ("model", "muscle_table", "dof_table", "controlled_dofs", "held_dofs"):
        assert name in fields, name
    config = config_class.model_validate(
        {
            "name": "x",
            "kind": module,
            "model": "myohand_r",
            "held_dofs": ["deviation_r"],
            "controlled_dofs": ["flexion_r", "pro_sup_r"],
        }
    )
    model = load_configured_model(config)
    assert model.held_dofs == ["deviation_r"]
    assert model.controlled_dofs == ["flexion_r", "pro_sup_r"]


def test_the_declared_problem_on_myoarm_r_has_no_rows_for_held_dofs(arm):
    from problems.movement_cme import MovementCMEProblem

    params = load_muscle_parameters(arm)
    time = np.arange(4) * 0.01
    q = np.tile(arm.neutral_posture, (4, 1))
    q[:, arm.dof_index(["shoulder_elv_r"])] = 0.5  # the held shoulder is put back to neutral
    problem = MovementCMEProblem.declare(
        arm, params, Trajectory("rest", time, q, 0 * q, 0 * q, ()), 1.0
    )
    assert problem.tau_inverse.shape == (4, 8)
    assert problem.controlled_dofs == tuple(arm.controlled_dofs)
    held = arm.held_index
    np.testing.assert_array_equal(
        problem.desired.q[:, held], np.tile(arm.held_posture[held], (4, 1))
    )
    np.testing.assert_allclose(problem.k_star_reference, k_star(arm))


def test_uniform_k_star_puts_the_levels_in_nm_per_rad():
    """stiffness_unit nm_per_rad (the seed's protocol for Figs. 3-4 to 3-7): K* = 1 N m/rad
    on every cDOF, so a level's desired stiffness is the level itself in N m/rad; the
    original model keeps Table 3-2's K*, and the K* table says where the value came from."""
    from ocp import build_movement, k_star, k_star_table, load_muscle_parameters, uniform_k_star
    from problems import MovementCMEProblem

    hand = load_model("myohand_r")
    table_k = k_star(hand).copy()
    uniform = uniform_k_star(hand)
    assert np.all(k_star(uniform) == 1.0) and np.array_equal(k_star(hand), table_k)
    sources = k_star_table(uniform).set_index("dof").loc[hand.controlled_dofs, "source"]
    assert set(sources) == {"uniform"}
    grasp = build_movement(uniform, "grasp", rate_hz=20)
    problem = MovementCMEProblem.declare(uniform, load_muscle_parameters(uniform), grasp, 1.5)
    assert np.all(problem.k_star_target == 1.5)
    with pytest.raises(ValueError, match="K\\*"):
        uniform_k_star(hand, 0.0)


# a 1-DOF MJCF with two tendon muscles named like two of MyoHand's
_PROBE_MJCF = """<mujoco model="probe">
  <worldbody>
    <body name="upper">
      <geom type="capsule" size="0.02" fromto="0 0 0 0 0 -0.3" mass="1"/>
      <site name="s0" pos="0.03 0 -0.05"/>
      <site name="s2" pos="-0.03 0 -0.05"/>
      <body name="lower" pos="0 0 -0.3">
        <joint name="elbow" type="hinge" axis="0 1 0" range="-1 1" limited="true"/>
        <geom type="capsule" size="0.02" fromto="0 0 0 0 0 -0.3" mass="1"/>
        <site name="s1" pos="0.03 0 -0.05"/>
        <site name="s3" pos="-0.03 0 -0.05"/>
      </body>
    </body>
  </worldbody>
  <tendon>
    <spatial name="t0"><site site="s0"/><site site="s1"/></spatial>
    <spatial name="t1"><site site="s2"/><site site="s3"/></spatial>
  </tendon>
  <actuator>
    <muscle name="ECRL_r" tendon="t0" force="1234"/>
    <muscle name="ECRB_r" tendon="t1" force="4321"/>
  </actuator>
</mujoco>
"""


@pytest.mark.parametrize("stem", ["myohand_r", "myoarm_r"])
def test_a_user_mjcf_named_like_a_shipped_model_derives_its_own_tables(tmp_path, stem):
    """Issue 26 item 3: any file named ``<stem>.xml`` picked up ``data/muscles_<stem>.csv``
    and ``data/dofs_<stem>.csv`` by its name (MyoHand's Fmax 337 N for this file's
    1234 N, or a DOF table of DOFs the file does not have). A shipped table belongs to the
    shipped model, identified by content: this file derives its own."""
    path = tmp_path / f"{stem}.xml"
    path.write_text(_PROBE_MJCF)
    model = load_model(str(path))
    params = load_muscle_parameters(model)
    np.testing.assert_array_equal(params.f_max, [1234.0, 4321.0])  # the file's own forces
    assert model.dofs["k_star_from"].tolist() == ["rule"]  # no shipped DOF row
    assert model.shipped_name is None


def test_a_shipped_model_is_recognised_by_its_content():
    """The shipped model by name gets its tables; the same compiled model compares equal,
    one with one force changed does not."""
    import copy

    from ocp.model import _compiled_myo_sim, _same_compiled_model, shipped_model_name

    assert shipped_model_name("myohand_r") == "myohand_r"
    assert load_model("myohand_r").shipped_name == "myohand_r"
    compiled = _compiled_myo_sim("myohand_r")[0]
    other = copy.copy(compiled)
    assert _same_compiled_model(other, compiled)
    other.actuator_gainprm[0, 2] *= 10
    assert not _same_compiled_model(other, compiled)
