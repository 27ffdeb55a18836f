name: grasp_ocp
kind: movement_cmes
description: |
  Grasp by both methods side by side: the seed's sequential CMEs and the CasADi trajectory
  optimisation through the ECC ODE (IPOPT), at stiffness any, 0 and 1 x K*, each forward
  simulated in MuJoCo (about 2 min on 2 cores).
seed: 0
model: myohand_r
movements: [grasp/neutral]
methods: [sequential, ocp]
stiffness: [any, 0, 1]
ocp: {solver: ipopt, method: multiple_shooting, integrator: model, substeps: 5, smoothing: 100}
diagnostics: false
on_failed_solve: count
