# The seed's experiment (Eckert et al. 2009, "Implementation and Results"):
# the subject stands, legs straight; the hamstrings of both legs are stimulated
# for 30 ms (bending), then the quadriceps for 30 ms (extension), and so on.
# The right knee is free, the left knee is held (isometric case).
name: swing_up
description: >-
  Standing, legs straight; hamstrings then quadriceps of both legs stimulated
  alternately, 30 ms each; right knee free, left knee held.
duration: 2.0            # s
step: 1.0e-3             # s, exchange step
body:
  posture: standing
  free_joints: [right_knee]
  passive:
    damping_n_m_s_per_rad: 0.3
    knee_ligament: true
geometry: muscles.yaml
muscles:
  right_quadriceps: {type: quadriceps, variant: new}
  right_hamstrings: {type: hamstrings, variant: new}
  left_quadriceps: {type: quadriceps, variant: new}
  left_hamstrings: {type: hamstrings, variant: new}
stimulation:
  - type: alternating
    first: [right_hamstrings, left_hamstrings]
    second: [right_quadriceps, left_quadriceps]
    burst: 0.030           # s [seed]
    start: 0.1             # s
    stop: 1.9              # s
    pulse_width: 4.5e-4    # s
    intensity: 0.08        # A
    frequency: 100.0       # Hz: three pulses per 30 ms burst
