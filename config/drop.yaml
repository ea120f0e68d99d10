# A drop onto the floor: the pelvis a free flyer, every joint held, the feet 2 cm
# above the floor (body.contact: fes_sim.body.contact, the default constants).
# The ankles are held dorsiflexed 0.08 rad and the body starts pitched so that the
# feet are flat: it leans forward over its feet, its centre of mass about 7 cm ahead
# of the ankles, inside the support of the contact points (upright, with the ankles
# at 0, it would sit 4 cm ahead of the heels and the landing would tip it back).
# It lands, rocks and comes to rest on its feet, its weight on the floor.
name: drop
description: >-
  Floating base, every joint held, dropped from 2 cm onto the floor: it lands
  and stands, the feet carrying its weight.
duration: 3.0            # s
step: 1.0e-3             # s
body:
  posture: standing
  free_flyer: true
  free_joints: []
  joint_angles_rad: {right_ankle_dorsiflexion: 0.08, left_ankle_dorsiflexion: 0.08}
  contact: true
  drop_height_m: 0.02
geometry: muscles.yaml
muscles:
  right_quadriceps: {type: quadriceps, variant: new}
stimulation: []
