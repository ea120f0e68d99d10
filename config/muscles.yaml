# Muscle paths of the seed's four muscles (fes_sim.body.geometry).
#
# moment_arm_m: signed moment arm (m), positive when the muscle's pull turns the
#   joint in its positive direction (knee and hip: flexion positive, see
#   fes_sim/body/urdf.py). A list gives polynomial coefficients in the joint
#   angle (rad): r = c0 + c1 q + ...
# reference_angle_rad: joint angle where the muscle is at its rest length
#   (eps = 0). Chosen: the seed's initial posture (standing, legs straight,
#   seed "Implementation and Results"), so the swing up starts at eps = 0
#   [unconfirmed: the seed gives no reference posture].
# rest_length_m: L0 = 49.2 cm for both muscles [seed Table 1].
#
# Knee moment arms: quadriceps about 4-5 cm, hamstrings about 3-4 cm
# [unconfirmed: no primary source found]; we take the middle of each range.
# In vivo effective quadriceps moment arms of 31.5-47.1 mm (males, 50 to 10 deg
# flexion; PMC4662057) and hamstring knee moment arms of 20-55 mm per head are
# consistent with these [secondary sources, unconfirmed].
# Hamstrings' hip moment arm: 6 cm, extension [unconfirmed; Visser et al. 1990
# (Eur J Appl Physiol 61:453) report that hip angle changes biceps femoris
# length much more than knee angle, i.e. a hip moment arm larger than the
# knee's; the value itself is a starting point to calibrate].
muscles:
  right_quadriceps:
    rest_length_m: 0.492
    joints:
      right_knee: {moment_arm_m: -0.045, reference_angle_rad: 0.0}
  right_hamstrings:
    rest_length_m: 0.492
    joints:
      right_knee: {moment_arm_m: 0.035, reference_angle_rad: 0.0}
      right_hip_flexion: {moment_arm_m: -0.06, reference_angle_rad: 0.0}
  left_quadriceps:
    rest_length_m: 0.492
    joints:
      left_knee: {moment_arm_m: -0.045, reference_angle_rad: 0.0}
  left_hamstrings:
    rest_length_m: 0.492
    joints:
      left_knee: {moment_arm_m: 0.035, reference_angle_rad: 0.0}
      left_hip_flexion: {moment_arm_m: -0.06, reference_angle_rad: 0.0}
