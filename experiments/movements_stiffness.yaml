name: movements_stiffness
kind: movement_cmes
description: |
  Seed Fig. 3-6B and 3-7B as the seed ran them: the 17 movements of Table 3-1 at desired
  stiffness 0 to 2 N m/rad in steps of 0.5 on every cDOF (stiffness_unit: nm_per_rad, not
  multiples of Table 3-2's K*), by the seed's sequential method and by the trajectory
  optimisation on the structure-exploiting interior point (ocp.solver: ipm, several times
  faster than IPOPT at these levels, docs/dynamic_cmes.md). The report's stiffness section
  gives r of measured stiffness against coactivation per cDOF for both methods side by
  side beside the seed's 0.77, the slopes of measured against desired stiffness, and the
  tracking and the OCP's solves per level; docs/dynamic_cmes.md ("The seed's stiffness
  protocol by the OCP") compares it with movements.yaml (levels in multiples of K*).
seed: 0
model: myohand_r
movements: [all]
methods: [sequential, ocp]
stiffness: [0, 0.5, 1, 1.5, 2]
stiffness_unit: nm_per_rad
uncontrolled_dofs: prescribed
solver: auto
weights: {torque: 1.0, metabolic: 1.0e-4, stiffness: 1.0e-3}
ocp: {drift_weight: 1.0, prior_weight: 0.01, solver: ipm}
executor: {workers: 2}
diagnostics: false
on_failed_solve: count
detail_movements: [grasp/neutral]
