# Isometric contractions: both knees held straight (the muscles at rest length),
# each muscle given a twitch, an unfused (10 Hz) and a fused (50 Hz) tetanus.
name: isometric
description: >-
  Both knees held; a twitch, then an unfused and a fused tetanus of each muscle
  in turn.
duration: 8.0            # s
step: 1.0e-3             # s
body:
  posture: standing
  free_joints: []
geometry: muscles.yaml
muscles:
  right_quadriceps: {type: quadriceps, variant: new}
  right_hamstrings: {type: hamstrings, variant: new}
  left_quadriceps: {type: quadriceps, variant: original}
  left_hamstrings: {type: hamstrings, variant: original}
stimulation:
  - {type: twitch, channels: [right_quadriceps, left_quadriceps], time: 0.2,
     pulse_width: 5.0e-4, intensity: 0.1}
  - {type: train, channels: [right_quadriceps, left_quadriceps], start: 0.8, duration: 1.0,
     pulse_width: 5.0e-4, intensity: 0.1, frequency: 10.0}
  - {type: train, channels: [right_quadriceps, left_quadriceps], start: 2.3, duration: 1.0,
     pulse_width: 5.0e-4, intensity: 0.1, frequency: 50.0}
  - {type: twitch, channels: [right_hamstrings, left_hamstrings], time: 4.0,
     pulse_width: 5.0e-4, intensity: 0.1}
  - {type: train, channels: [right_hamstrings, left_hamstrings], start: 4.6, duration: 1.0,
     pulse_width: 5.0e-4, intensity: 0.1, frequency: 10.0}
  - {type: train, channels: [right_hamstrings, left_hamstrings], start: 6.1, duration: 1.0,
     pulse_width: 5.0e-4, intensity: 0.1, frequency: 50.0}
