# The isokinetic ride of config/cycling_isokinetic.yaml for 6 min with every muscle's
# fatigue on: how much of its power the ride loses (20-50 % in 6 min; Haapala et al. 2008,
# J NeuroEng Rehabil: about 30 % of the knee's power in 4 min). docs/cycling.md.
name: cycling_fatigue
description: >-
  Motor-held crank at 60 rpm for 6 min, the EMA team's crank-angle pattern, fatigue on.
duration: 360.0          # s
step: 1.0e-3             # s
body:
  passive:
    damping_n_m_s_per_rad: 0.27
    knee_ligament: true
geometry: lower_limb.yaml
cycling:
  setup: recumbent_trike
  start_angle_deg: 0.0
  load: {type: isokinetic, cadence_rpm: 60.0}
muscles:
  right_vasti: {variant: new, fatigue: true}
  right_rectus_femoris: {variant: new, fatigue: true}
  right_hamstrings: {variant: new, fatigue: true}
  right_gluteus_maximus: {variant: new, fatigue: true}
  left_vasti: {variant: new, fatigue: true}
  left_rectus_femoris: {variant: new, fatigue: true}
  left_hamstrings: {variant: new, fatigue: true}
  left_gluteus_maximus: {variant: new, fatigue: true}
stimulation:
# The pattern's intensity (A) is calibrated by us to a steady 50 rpm on the trike over
# the last 20 s of cycling.yaml (the EMA team's riders' cadence; measured 49.9 rpm,
# docs/cycling.md); pulse width 500 us as the EMA team's; 30 Hz [chosen].
  - {type: crank_angle, pattern: ema, pulse_width: 5.0e-4, intensity: 0.0437,
     frequency: 30.0}
