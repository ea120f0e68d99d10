# A kick, free multi-joint: seated, the right hip (flexion), knee and ankle
# (dorsiflexion) free, every other joint held. The quadriceps (vasti, rectus
# femoris) extend the knee, then the hamstrings flex it back; the iliopsoas,
# fully stimulated throughout, pulls the thigh up and the tibialis anterior
# lifts the foot. The thigh rests on a seat (passive.seat): the seat holds it
# up and never down, so the iliopsoas lifts it off.
name: kick
description: >-
  Seated, right hip, knee and ankle free; quadriceps then hamstrings, with
  iliopsoas and tibialis anterior.
duration: 1.5            # s
step: 1.0e-3             # s
body:
  posture: seated
  free_joints: [right_hip_flexion, right_knee, right_ankle_dorsiflexion]
  passive:
    damping_n_m_s_per_rad: 0.3
    knee_ligament: true
    seat: true
geometry: lower_limb.yaml
muscles:
  right_vasti: {variant: new}
  right_rectus_femoris: {variant: new}
  right_hamstrings: {variant: new}
  right_iliopsoas: {variant: new}
  right_tibialis_anterior: {variant: new}
stimulation:
  - {type: train, channels: [right_iliopsoas], start: 0.0, duration: 1.5,
     pulse_width: 5.0e-4, intensity: 0.1, frequency: 30.0}
  - {type: train, channels: [right_tibialis_anterior], start: 0.1, duration: 1.2,
     pulse_width: 3.0e-4, intensity: 0.06, frequency: 30.0}
  - {type: train, channels: [right_vasti, right_rectus_femoris], start: 0.1, duration: 0.5,
     pulse_width: 4.0e-4, intensity: 0.05, frequency: 30.0}
  - {type: train, channels: [right_hamstrings], start: 0.7, duration: 0.3,
     pulse_width: 3.0e-4, intensity: 0.045, frequency: 30.0}
