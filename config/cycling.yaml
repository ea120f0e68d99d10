# FES cycling on a recumbent trike on flat ground: the EMA team's stimulation pattern by
# crank angle (quadriceps, hamstrings, gluteus of both legs), 60 s. The rider sits as in
# de Sousa et al. 2019's model (pelvis reclined 45 deg, crank centre 0.70 m ahead), ankles
# held at 0 by orthoses; the trike is opty's (85 kg, 0.3 m wheels, gear ratio 2). The crank
# starts at 50 rpm (a helper's push). docs/cycling.md.
name: cycling
description: >-
  Recumbent trike, the EMA team's crank-angle pattern on quadriceps, hamstrings and
  gluteus of both legs, 60 s.
duration: 60.0           # s
step: 1.0e-3             # s
body:
  passive:
    damping_n_m_s_per_rad: 0.27
    knee_ligament: true
geometry: lower_limb.yaml
cycling:
  setup: recumbent_trike
  start_angle_deg: 0.0
  start_cadence_rpm: 50.0
  load: {type: trike}
muscles:
  right_vasti: {variant: new}
  right_rectus_femoris: {variant: new}
  right_hamstrings: {variant: new}
  right_gluteus_maximus: {variant: new}
  left_vasti: {variant: new}
  left_rectus_femoris: {variant: new}
  left_hamstrings: {variant: new}
  left_gluteus_maximus: {variant: new}
stimulation:
# The pattern's intensity (A) is calibrated by us to a steady 50 rpm on the trike over
# the last 20 s of cycling.yaml (the EMA team's riders' cadence; measured 49.9 rpm,
# docs/cycling.md); pulse width 500 us as the EMA team's; 30 Hz [chosen].
  - {type: crank_angle, pattern: ema, pulse_width: 5.0e-4, intensity: 0.0437,
     frequency: 30.0}
