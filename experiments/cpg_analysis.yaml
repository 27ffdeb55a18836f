name: cpg_analysis
kind: cpg_analysis
description: |
  Seed chapter 4 (docs/spec.md, section 3), the analyses of the bilateral CPG with the seed's
  Table 1: phases against Halbertsma and speed against Goslow (Fig. 4-2), the velocity
  hypothesis u -> V (Fig. 4-5), precision and CPU time of analytic vs Maclaurin 2..9 vs
  RK4 against a 40-digit reference with the speed-up at equal error (Fig. 4-3),
  vectorized evaluation of 10^5 parameter sets, sensitivity at 1% and 10%, and
  asymmetric gaits and steering from uncoupled gains and weights (Fig. 4-6, 4-7).
  A few minutes on 2 cores.
seed: 0
analyses: [phenomenology, precision, throughput, sensitivity, asymmetry]
velocity_inputs: 10
precision_sets: 30
precision_cycle: 1.25
reference_digits: 40
throughput_sets: 100000
sensitivity_sets: 100000
sensitivity_periodic_sets: 5000
asym_grid: 7
asym_span: 0.33
hip_width: 0.5
