# Identification protocol: one quadriceps, seated, knee held straight (a dynamometer), 10 s.
# Twitches, trains at 10, 20, 33 and 50 Hz, several pulse widths and intensities, and a
# pulse-width ramp: what `fes-sim identify` needs to tell the model's parameters apart
# (docs/identification.md: what each part identifies, and the recovery it gives).
# Change `model` to fit another family on the same protocol.
name: identification
description: >-
  Knee held straight; twitches, trains at 10-50 Hz, pulse widths 150-500 us and
  intensities 40-100 mA on the right quadriceps, for model identification.
duration: 10.0           # s
step: 1.0e-3             # s
body:
  posture: seated
  seated_knee_flexion_rad: 1.5707963267948966
  joint_angles_rad: {right_knee: 0.0}   # knee straight: the quadriceps at rest length
  free_joints: []
geometry: muscles.yaml
muscles:
  right_quadriceps: {type: quadriceps, variant: new}
stimulation:
  # Twitches: rise and relaxation of a single pulse (u_p, u_m, t_c, t_tr; Ding: tau1, tau2).
  - {type: twitch, channels: right_quadriceps, time: 0.2, pulse_width: 5.0e-4, intensity: 0.1}
  - {type: twitch, channels: right_quadriceps, time: 0.7, pulse_width: 2.5e-4, intensity: 0.06}
  # Trains: summation and fusion (frequency dependence; Ding: tau_c, km_rest, r0_km).
  - {type: train, channels: right_quadriceps, start: 1.2, duration: 1.0,
     pulse_width: 5.0e-4, intensity: 0.1, frequency: 10.0}
  - {type: train, channels: right_quadriceps, start: 2.7, duration: 1.0,
     pulse_width: 3.0e-4, intensity: 0.1, frequency: 20.0}
  - {type: train, channels: right_quadriceps, start: 4.2, duration: 0.8,
     pulse_width: 5.0e-4, intensity: 0.05, frequency: 33.0}
  # Fused tetanus: the plateau (f_m, k_s, k_m; Ding: a_rest).
  - {type: train, channels: right_quadriceps, start: 5.5, duration: 1.0,
     pulse_width: 5.0e-4, intensity: 0.1, frequency: 50.0}
  # Pulse-width ramp at 30 Hz: recruitment (DEMAR eq. 6; Ding 2007: pd0, pdt).
  - {type: ramp, channels: right_quadriceps, start: 7.0, duration: 1.5,
     pulse_width_start: 1.5e-4, pulse_width_end: 5.0e-4, intensity: 0.08, frequency: 30.0,
     update: 0.1}
  - {type: twitch, channels: right_quadriceps, time: 9.2, pulse_width: 4.0e-4, intensity: 0.04}
