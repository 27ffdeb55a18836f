# Movement library (seed Table 3-1, data/seed_movements_ch3.csv), MyoHand DOF names.
#
# Positions are keywords or numbers (rad):
#   low / high: the low / high end of the DOF's range moved in by 5% of ROM (90% ROM used);
#   neutral: the model's neutral posture (0, or mid-range when 0 is outside the range).
# Patterns (all segments minimum-jerk, bell-shaped velocity; holds of `end_hold_s` at both ends):
#   out_and_back: `from` -> `to` in duration/2, then back in duration/2.
#   two_sided:    neutral -> `to` -> neutral, hold `mid_hold_s`, -> `from` -> neutral;
#                 four equal segments over duration - mid_hold_s.
# Variants set the wrist pronation-supination start: pronated = high, supinated = low end
# of pro_sup_r (PT and PQ, the pronators, drive pro_sup_r towards +; docs/model.md).
defaults:
  end_hold_s: 0.25
  rate_hz: 100
variants:
  neutral: {pro_sup_r: neutral}
  pronated: {pro_sup_r: high}
  supinated: {pro_sup_r: low}
movements:
  grasp:
    description: All fingers from fully extended to fully flexed and back; the thumb from extended adducted to flexed abducted and back.
    duration_s: 1.0
    pattern: out_and_back
    moving:
      cmc_flexion_r: [low, high]
      cmc_abduction_r: [low, high]
      mcp2_flexion_r: [low, high]
      pm2_flexion_r: [low, high]
      md2_flexion_r: [low, high]
      mcp3_flexion_r: [low, high]
      pm3_flexion_r: [low, high]
      md3_flexion_r: [low, high]
      mcp4_flexion_r: [low, high]
      pm4_flexion_r: [low, high]
      md4_flexion_r: [low, high]
      mcp5_flexion_r: [low, high]
      pm5_flexion_r: [low, high]
      md5_flexion_r: [low, high]
  grasp_with_wrist:
    description: Grasp while the wrist moves from neutral to fully flexed and back.
    duration_s: 1.0
    pattern: out_and_back
    like: grasp
    moving:
      flexion_r: [neutral, high]
  thumb_opposition:
    description: Thumb from flexed-adducted to flexed-abducted and back.
    duration_s: 1.0
    pattern: out_and_back
    hold: {cmc_flexion_r: high}
    moving:
      cmc_abduction_r: [low, high]
  thumb_pinch:
    description: Thumb from extended adducted to flexed abducted and back.
    duration_s: 1.0
    pattern: out_and_back
    moving:
      cmc_flexion_r: [low, high]
      cmc_abduction_r: [low, high]
  wrist_fe:
    description: Wrist to flexed and back to neutral, hold 500 ms, to extended and back.
    duration_s: 2.0
    mid_hold_s: 0.5
    pattern: two_sided
    moving:
      flexion_r: [low, high]
  wrist_ps:
    description: Wrist to fully pronated and back, hold 500 ms, to fully supinated and back.
    duration_s: 2.0
    mid_hold_s: 0.5
    pattern: two_sided
    moving:
      pro_sup_r: [low, high]
  fist_fe:
    description: Same as wrist_fe while holding all fingers and thumb in a fist.
    duration_s: 2.0
    mid_hold_s: 0.5
    pattern: two_sided
    hold: {cmc_flexion_r: high, cmc_abduction_r: high, mcp2_flexion_r: high, pm2_flexion_r: high, md2_flexion_r: high, mcp3_flexion_r: high, pm3_flexion_r: high, md3_flexion_r: high, mcp4_flexion_r: high, pm4_flexion_r: high, md4_flexion_r: high, mcp5_flexion_r: high, pm5_flexion_r: high, md5_flexion_r: high}
    moving:
      flexion_r: [low, high]
