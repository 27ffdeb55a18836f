name: solver_comparison
kind: static_postures
description: |
  Solver comparison for static CMEs: the fast path (compiled active-set box least squares,
  DAQP, SciPy BVLS) against the CVXPY + Clarabel / OSQP reference, side by side in one run
  on 5,000 seeded random postures x 6 stiffness levels, 400 of them checked against the
  reference (objective to 1e-6, active set, activations to 1e-5). Tables reference_check
  and solver_timing carry the comparison.
seed: 0
model: myohand_r
kinematics: polynomial        # or mujoco (then stiffness_derivative: central_difference)
polynomial_mode: exact        # M = dL/dq term by term, so dM/dq is d2L/dq2
stiffness_derivative: exact   # or central_difference (the seed's, dq = 1% ROM)
n_levels: 5
level_fraction: 0.9
stiffness_levels: [any, 0, 0.5, 1, 1.5, 2]
gravity: true
full: false
n_postures: 5000
chunk_size: 2500
executor:
  kind: local
  workers: 2
solver: auto                  # native (needs gcc), else daqp + polish, else bvls + polish
resume: true
reference_postures: 400
derivative_postures: 2000
