name: movements_any
kind: movement_cmes
description: |
  Issue 16, item 4: the 17 movements at "any" (no stiffness rows) by both methods, each
  solution forward-simulated again 8 times with its excitations perturbed by 1% noise
  (forward_spread). The report says, per movement where the OCP tracks worse than the
  sequential method, whether the perturbed OCP reaches the sequential tracking: without
  stiffness the open-loop check is chaotic on DOFs of negative stiffness (thumb CMC).
seed: 0
model: myohand_r
movements: [all]
methods: [sequential, ocp]
stiffness: [any]
uncontrolled_dofs: prescribed
solver: auto
weights: {torque: 1.0, metabolic: 1.0e-4, stiffness: 1.0e-3}
ocp: {drift_weight: 1.0, prior_weight: 0.01}
forward_spread: {noise: 0.01, repeats: 8}
executor: {workers: 2}
diagnostics: false
on_failed_solve: count
detail_movements: [grasp/neutral]
