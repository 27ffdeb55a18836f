name: solver_comparison
kind: static_postures
description: |
  Solver comparison for static CMEs, side by side in one run on the same problems: the
  fast path (native C active set, all levels of a block of grid postures in one call,
  warm-started along the grid's neighbours and the levels, as in the sweep), the stacked
  batch backends (native cold, DAQP + polish, SciPy BVLS) and CVXPY + Clarabel / OSQP
  re-solving the DPP problem per posture, checked against an independent interior-point
  solve (CVXPY + Clarabel, tight, unrefined: objective to 1e-6, active set, activations
  to 1e-5; 40-digit certificates decide where it disagrees, as its activations are good
  to ~1e-4 only).
  400 postures = 16 random aligned blocks of 25 grid postures, x 6 stiffness levels.
  Tables solver_comparison (median/IQR µs per QP, QPs/s, gaps, violations, failures,
  speed-up), reference_check and solver_timing; figure solver_comparison. The sweep itself
  is a seeded random subset of 5,000 postures.
seed: 0
model: myohand_r
kinematics: polynomial        # or exact (MuJoCo; then stiffness_derivative: central_difference)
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
