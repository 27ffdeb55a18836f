name: emg_control
kind: emg_control
description: |
  Seed Fig. 3-10 on a SYNTHETIC subject (the seed's recordings are not public): CMEs of the
  17 movements at 1 x K* (seed sequential method), 16 synthetic EMG channels over the
  seed's 14 muscles (ocp/emg/synthetic.py), the seed's processing, PCA (99%) + linear
  regression EMG scores -> CME scores, decoded CMEs forward-simulated in MuJoCo; with and
  without the seed's selection, the loop time, and a noise / crosstalk sweep.
seed: 0
model: myohand_r
movements: [all]              # or a list of 'name/variant' keys
stiffness: 1.0                # CMEs at 1 x K* (Table 3-2)
solver: clarabel
weights: {torque: 1.0, metabolic: 1.0e-4, stiffness: 1.0e-3}
uncontrolled_dofs: prescribed
subject:                      # the SYNTHETIC virtual subject, fixed by its seed
  seed: 7
  repetitions: 10
  rate_hz: 2000.0
  amplitude_mv: 1.0           # EMG amplitude per unit excitation
  delay_s: 0.05               # electromechanical delay (EMG leads the CMEs)
  timing_jitter_s: 0.03       # SD of the subject's timing per repetition
  gain_sd: 0.3                # log-normal electrode gains
  drift_sd: 0.05              # log-gain random-walk step between repetitions
  crosstalk: 0.15             # fraction of each neighbouring electrode's signal
  motor_noise: 0.2            # signal-dependent drive noise (relative SD)
  sensor_noise_mv: 0.01
  offset_mv: 0.05
  rest_s: 0.5                 # quiet segment for the threshold
  ramp_s: 0.2
  dropout_probability: 0.05   # NaN drop-outs, to exercise nan_policy
  dropout_s: 0.05
processing:                   # the seed's chain (ocp/emg/processing.py)
  demean: true
  rectify: true
  threshold: {mode: quiet_segment, k_sd: 3.0}   # mean + 3 SD of the first 0.4 s
  lowpass_hz: 10.0            # 2nd-order Butterworth, zero phase
  filter_order: 2
  target_rate_hz: 100.0
  nan_policy: interpolate     # or reject: the repetition is left out and listed
test_repetitions: [9, 10]
regression: {variance: 0.99, method: lstsq, bound: 1.0, solver: clarabel}
selection:                    # the seed's: 5 worst movements, 2/10 worst repetitions
  enabled: true
  drop_worst_movements: 5
  drop_worst_repetitions: 2
sweep:
  enabled: true
  movements: [grasp/neutral, thumb_opposition/neutral, wrist_fe/neutral, fist_fe/neutral]
  levels:                     # subject parameter -> values (the others as configured)
    motor_noise: [0.0, 0.5, 1.0]
    crosstalk: [0.0, 0.25, 0.5]
    delay_s: [0.0, 0.05, 0.1]
timing: {decoder_frames: 5000, repeats: 5}
trace_movement: grasp/neutral
