name: ocp_solvers
kind: ocp_solvers
description: |
  The reachable-activation OCP of dynamic CMEs by IPOPT (the reference) and by the
  Gauss-Newton SQP on HPIPM (solvers/reachable_sqp.py) and by the structure-exploiting
  interior point (solvers/reachable_ipm.py), side by side in one run from the
  same warm start: iterations, ms per iteration, wall and CPU seconds, the objective at
  the optimum (relative difference from IPOPT's) and the tracking in % of ROM. A benchmark:
  table ocp_solver_comparison, with the load average at the start and end of the run.
model: myohand_r
movements: [grasp/neutral, wrist_ps/neutral, thumb_opposition/neutral, wrist_fe/neutral, fist_fe/neutral]
stiffness: [0, 1]
solvers: [ipopt, sqp_hpipm, ipm]
