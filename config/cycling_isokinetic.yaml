# An isokinetic FES ride: a motor holds the crank at 60 rpm and the muscles' power is
# measured, as in the ergometer studies of complete SCI (Szecsi, Straube & Fornusek 2014,
# J NeuroEng Rehabil 11:123: 8-35 W at 60 rpm). The rider, the muscles and the EMA
# pattern at its intensity are those of config/cycling.yaml. docs/cycling.md.
name: cycling_isokinetic
description: >-
  Motor-held crank at 60 rpm, the EMA team's crank-angle pattern as in cycling.yaml;
  the muscles' mean power.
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
  load: {type: isokinetic, cadence_rpm: 60.0}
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
