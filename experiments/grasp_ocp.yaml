name: grasp_ocp
kind: movement_cmes
description: |
  Grasp by both methods side by side: the seed's sequential CMEs and the CasADi trajectory
  optimisation (reachable-set formulation: excitations eliminated, exact ECC, linearised
  drift cost; IPOPT), at stiffness any, 0 and 1 x K*, each forward simulated in MuJoCo.
seed: 0
model: myohand_r
movements: [grasp/neutral]
methods: [sequential, ocp]
stiffness: [any, 0, 1]
ocp: {drift_weight: 1.0}      # formulation: reachable (default); shooting is the alternative
diagnostics: false
on_failed_solve: count
