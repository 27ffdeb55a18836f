name: cpg_fit
kind: cpg_fit
description: |
  Seed chapter 4 (docs/spec.md, section 3), the fit: Jc of eq. 4-4 over the six inputs u = 0.1..1.5,
  minimised by the CasADi NLP multi-start (IPOPT) and by the seed's SciPy route (brute
  force, then basin hopping with COBYLA, L-BFGS-B, Powell, TNC), cost and wall time side
  by side; every optimum validated by the event simulator; the fitted phases against
  Halbertsma over the walking range (Fig. 4-2), the parameter spread (Fig. 4-4) and the
  optimum without M (Fig. 4-9A). A few minutes on 2 cores.
seed: 0
nlp_starts: 20
nlp_max_multiplier: 0.9
nlp_max_iter: 500
scipy: {n_seeds: 1, n_brute: 256, niter: 3, local_maxiter: 30}
phase_inputs: 57
outtakes: true
