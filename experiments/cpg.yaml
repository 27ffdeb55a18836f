name: cpg
kind: cpg
description: |
  Seed chapter 4 (SPEC 3): the bilateral Brown-type CPG with the seed's Table 1 against
  Halbertsma and Goslow (Fig. 4-2, 4-5), analytic vs Maclaurin vs RK4 precision and CPU
  time (Fig. 4-3), vectorized evaluation of 10^5 parameter sets, the CasADi NLP
  multi-start against the seed's SciPy route (Fig. 4-4), and asymmetric gaits from
  uncoupled gains and weights (Fig. 4-6, 4-7). Small budgets: about 2-3 min on 2 cores.
seed: 0
analyses: [phenomenology, precision, throughput, sensitivity, fit, asymmetry, outtakes]
sensitivity_sets: 100000
sensitivity_periodic_sets: 5000
velocity_inputs: 10
precision_sets: 30
precision_u: 0.4
throughput_sets: 100000
nlp_starts: 20
scipy: {n_seeds: 1, n_brute: 32, niter: 1, local_maxiter: 30}
asym_grid: 7
asym_span: 0.33
hip_width: 0.5
