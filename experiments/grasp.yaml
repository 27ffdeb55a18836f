name: grasp
kind: movement_cmes
description: |
  Seed Fig. 3-8/3-9 in small: the grasp movement (neutral wrist, Table 3-1) on MyoHand,
  100 Hz minimum-jerk over 90% ROM, solved with the seed's sequential method (per-frame QP
  with FV, finite-difference adot, analytic inverse ECC) and forward-simulated in MuJoCo.
seed: 0
model: myohand_r
movements: [grasp/neutral]
methods: [sequential]        # add ocp for the trajectory optimisation (movements.yaml)
stiffness: [any, 0, 1]        # multiples of K* (Table 3-2); "any" = no stiffness rows
uncontrolled_dofs: prescribed # non-controlled DOFs follow the desired trajectory
solver: auto                  # per-frame QPs: native batch box-LSQ; clarabel, osqp: CVXPY
weights: {torque: 1.0, metabolic: 1.0e-4, stiffness: 1.0e-3}
inverse_ecc: analytic         # the seed's eq. 3-8; "discrete" inverts the forward integrator
activation_rate: central
diagnostics: true             # re-run with each source of deviation removed in turn
on_failed_solve: error
