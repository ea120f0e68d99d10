# Pendulum (Wartenberg) test: seated, thigh horizontal, the right shank released
# from the horizontal (knee straight) and left to swing; no stimulation.
# Target (a published trace, docs/validation.md): about 8 oscillations in 8.55 s, first
# periods 1.10, 1.10, 1.09 s.
name: pendulum
description: >-
  Seated, right shank released from the horizontal, no stimulation; passive
  damping and knee ligament moments on.
duration: 10.0           # s
step: 1.0e-3             # s
body:
  posture: seated
  seated_knee_flexion_rad: 1.5707963267948966
  joint_angles_rad: {right_knee: 0.0}
  free_joints: [right_knee]
  passive:
    damping_n_m_s_per_rad: 0.3
    knee_ligament: true
geometry: muscles.yaml
muscles:
  right_quadriceps: {type: quadriceps, variant: new}
  right_hamstrings: {type: hamstrings, variant: new}
stimulation: []
