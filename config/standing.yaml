# Standing in a standing frame with FES of the knee extensors. The model: the pelvis
# slides vertically only (body.pelvis_vertical: the frame holds it in the horizontal
# plane and in rotation, and carries none of its weight); the hip flexion, knee and
# ankle dorsiflexion of both legs are free, every other joint held; the feet stand on
# the floor (body.contact, fes_sim.body.contact). The knees start flexed 20 deg, the
# hips flexed 10.14 deg and the ankles dorsiflexed 9.86 deg: the soles flat (hip - knee
# + ankle = 0) and each ankle centre straight below its hip (Human 36 thigh and shank
# of the default subject); the soles touch the floor. Both vasti are stimulated from
# t = 0: a 0.3 s train at 60 mA catches the sinking body and extends the knees, then
# 50 mA holds them locked against the knee ligament. The frame's stop
# (body.frame_stop_m) catches the pelvis 0.20 m below its upright height: with
# `stimulation: []` the knees fold and the body sits on it.
# Friction: the tanh law creeps under a tangential load at v_0 atanh(f / (mu F_n))
# (docs/contact.md); v_0 = 0.02 m/s [chosen by us: the ankles creep 0.5 mm over the
# last 8 s, against 1.7 mm with the contact default 0.05 m/s; 8 body sub-steps per
# 1 ms (Body.substeps), where OpenSim's 0.01 m/s would need 15].
name: standing
description: >-
  Standing frame, pelvis free vertically, hips, knees and ankles free, feet on the
  floor; both vasti stimulated lock the knees from 20 deg of flexion.
duration: 10.0           # s
step: 1.0e-3             # s
body:
  posture: standing
  pelvis_vertical: true
  contact: {transition_speed_m_s: 0.02}
  frame_stop_m: 0.20
  free_joints: [right_hip_flexion, right_knee, right_ankle_dorsiflexion,
                left_hip_flexion, left_knee, left_ankle_dorsiflexion]
  joint_angles_rad:
    right_hip_flexion: 0.17697095           # 10.14 deg
    right_knee: 0.34906585                  # 20 deg
    right_ankle_dorsiflexion: 0.17209490    # 9.86 deg
    left_hip_flexion: 0.17697095
    left_knee: 0.34906585
    left_ankle_dorsiflexion: 0.17209490
geometry: lower_limb.yaml
muscles:
  right_vasti: {variant: new}
  left_vasti: {variant: new}
stimulation:
  - {type: train, channels: [right_vasti, left_vasti], start: 0.0, duration: 0.3,
     pulse_width: 4.0e-4, intensity: 0.06, frequency: 30.0}
  - {type: train, channels: [right_vasti, left_vasti], start: 0.3, duration: 9.7,
     pulse_width: 4.0e-4, intensity: 0.05, frequency: 30.0}
