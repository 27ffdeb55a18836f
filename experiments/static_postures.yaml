name: static_postures
kind: static_postures
description: |
  Seed chapter 3, static part, on MyoHand: static CMEs over the 5^8 posture dataset
  (levels evenly over 90% of each cDOF's ROM, other DOFs at neutral, gravity on, forearm
  fixed as MyoHand is compiled) at the stiffness levels any, 0, 0.5, 1, 1.5, 2 x K*.
  Exact stiffness rows from the polynomial kinematics, the native (C active-set) fast path
  (all levels of a chunk in one call, warm-started along the grid) checked against the
  CVXPY reference, and the seed's Fig. 3-3 to 3-7. The default solves all 390,625
  postures: ~65 CPU s of sweep (97 s wall measured at load 4 on the 2 cores, 158 s at
  load 6, ~45 s projected on idle cores), plus a one-off ~50 s polynomial fit; set
  `full: false` and `n_postures` for a seeded random subset.
seed: 0
model: myohand_r
kinematics: polynomial        # or exact (MuJoCo; then stiffness_derivative: central_difference)
polynomial_mode: exact        # M = dL/dq term by term, so dM/dq is d2L/dq2
stiffness_derivative: exact   # or central_difference (the seed's, dq = 1% ROM)
n_levels: 5
level_fraction: 0.9
stiffness_levels: [any, 0, 0.5, 1, 1.5, 2]
gravity: true
full: true                    # false: a seeded random subset of n_postures
n_postures: 20000
chunk_size: 20000
executor:
  kind: local
  workers: 2
solver: auto                  # native (needs gcc), else daqp + polish, else bvls + polish
resume: true
reference_postures: 60
derivative_postures: 2000
