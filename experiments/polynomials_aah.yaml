name: polynomials_aah
kind: polynomials
description: |
  Seed chapter 2 on the seed's own OpenSim model, AAH (ocp/data/models/aah, MIT licence):
  length and moment-arm polynomials (UP, CP, exact) of the seed's actuators over its 18
  DOFs (seed Tables 2-4 and 2-5), sampled in an OpenSim worker process (moment arms
  dL/dq by central differences), validated on midpoint / Sobol test postures, with the
  spline baseline, the benchmark against OpenSim and the structure analysis.
  29 of the seed's 33 actuators exist in AAH: FPB, OP, APB and ADPT do not. The 13 other
  independent coordinates of AAH (thorax translations, shoulder, elbow, wrist deviation,
  CMC1 opposition, MCP abduction) are held at neutral, as the seed held them.
  Needs the opensim extra; see docs/opensim.md for the load and the seed's figures.
seed: 0
model: RightArmAndHand.osim   # the bundled AAH (a path to any .osim file works too)
muscles: [RA_BIClong, RA_BICshort, RA_SUP, RA_PT, RA_PQ,
          RA_ECRL, RA_ECRB, RA_ECU, RA_FCR, RA_FCU, RA_PL,
          RA_FDS5, RA_FDS4, RA_FDS3, RA_FDS2, RA_FDP5, RA_FDP4, RA_FDP3, RA_FDP2,
          RA_EDM, RA_ED5, RA_ED4, RA_ED3, RA_ED2, RA_EIP,
          RA_EPL, RA_EPB, RA_FPL, RA_APL]
modes: [unconstrained, constrained, exact]
max_power_length: 5
max_power_moment_arm: 4
sampling:
  grid_points: 9
  min_grid_points: 5
  max_grid_size: 5000
  random_design: sobol
  n_samples: 2048
  n_test_samples: 1024
  hold_dofs: [Thorax_tra1, Thorax_tra2, Thorax_tra3, ra_sh_elv_angle, ra_sh_elv, ra_sh_rot,
              ra_el_e_f, ra_wr_rd_ud, ra_cmc1_opp, ra_mcp2_ad_ab, ra_mcp3_rd_ud,
              ra_mcp4_ad_ab, ra_mcp5_ad_ab]
full: false
cache: true
spline_max_dofs: 3
benchmark_modes: [constrained, exact]
benchmark_postures: 1000
benchmark_repeats: 7
structure: true
