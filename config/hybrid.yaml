# FES and will together: config/voluntary.yaml's isometric knees and raw EMG
# bursts (30, 60 and 100 % MVC in the quadriceps), plus a 40 Hz stimulation
# train on each quadriceps from 0.2 to 2.0 s: alone before the first burst,
# with it during. Stimulation recruits alpha of the motor units (0.49 at these
# settings, DEMAR eq. 6); will recruits the share a of the rest, a (1 - alpha),
# so together they never pass full recruitment (docs/emg.md).
name: hybrid
description: >-
  Both knees held; the EMG bursts of voluntary.yaml plus a 40 Hz stimulation
  train of partial recruitment on each quadriceps over the first burst.
duration: 6.0            # s
step: 1.0e-3             # s
body:
  posture: standing
  free_joints: []
geometry: muscles.yaml
muscles:
  right_quadriceps:
    type: quadriceps
    variant: new
    voluntary: {file: voluntary_emg.csv, signal: raw, mvc: 0.2647}   # mvc in mV
  right_hamstrings:
    type: hamstrings
    variant: new
    voluntary: {file: voluntary_emg.csv, signal: raw, mvc: 0.2647}
  left_quadriceps:
    type: quadriceps
    model: ding2003
    voluntary: {file: voluntary_emg.csv, signal: raw, mvc: 0.2647}
stimulation:
  - {type: train, channels: [right_quadriceps, left_quadriceps], start: 0.2, duration: 1.8,
     pulse_width: 4.0e-4, intensity: 0.055, frequency: 40.0}
