name: movements
kind: movement_cmes
description: |
  Seed Fig. 3-8/3-9: all 17 movements of Table 3-1 x 6 stiffness levels x both methods
  (the seed's sequential method and the CasADi trajectory optimisation, reachable-set
  formulation with the linearised drift cost), each forward-simulated in MuJoCo.
  The 102 cases run on two worker processes; see docs/dynamic_cmes.md for the timings.
seed: 0
model: myohand_r
movements: [all]
methods: [sequential, ocp]
stiffness: [any, 0, 0.5, 1, 1.5, 2]
uncontrolled_dofs: prescribed
solver: auto
weights: {torque: 1.0, metabolic: 1.0e-4, stiffness: 1.0e-3}
ocp: {drift_weight: 1.0, prior_weight: 0.01}  # formulation: reachable (default), solver: auto (ipm)
executor: {workers: 2}       # one movement x level per chunk
diagnostics: false
on_failed_solve: count       # a failed OCP is listed in ocp_stats, never used as a result
detail_movements: [grasp/neutral]
