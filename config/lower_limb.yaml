# Lower-limb muscle paths and human muscle properties (fes_sim.body.paths).
#
# Nine muscles per leg; the right leg is given in full, the left leg is its
# mirror image (mirror_of). Every number below is copied from the source model
# (see `source`) as it is written there, in its own frames and units (m, N,
# rad); fes_sim.body.paths maps the points to the Human 36 segment frames and
# scales them with the subject (docs/lower_limb.md).
#
# Per muscle:
#   heads_n: the source muscles lumped into this one and their maximal
#     isometric forces (N, the source's max_isometric_force).
#   path_of: the head whose path, optimal fibre length and tendon slack length
#     are used: the head with the largest maximal isometric force. The
#     lumped muscle's force is the sum of its heads' (max_isometric_force_n).
#   optimal_fibre_length_m, tendon_slack_length_m (m),
#   pennation_at_optimal_rad (rad): the path_of head's values, unscaled.
#   points, origin to insertion, in the source body frames (x forward, y up,
#     z right; pelvis, femur, tibia, calcn):
#     location_m: fixed point (m);
#     active_when + range_rad: a ConditionalPathPoint, on the path only while
#       that source coordinate is in the closed range (rad, source sign:
#       knee_angle is negative in flexion);
#     moving_with + x, y, z: a MovingPathPoint, each coordinate (m) a SimmSpline
#       of that source coordinate (rad).
# Lumping: vasti = vas_lat (path) + vas_med + vas_int; hamstrings = semimem
# (path) + semiten + bifemlh; gluteus_maximus = glut_max2 (path) + glut_max1
# + glut_max3; iliopsoas = psoas (path) + iliacus; gastrocnemius = med_gas
# (path) + lat_gas. The others are single source muscles.
# Scaling with the subject (PathGeometry.scaled_properties of
# fes_sim.body.paths.geometry): forces times (M / source mass_kg)^(2/3); fibre
# and tendon slack lengths times the ratio of the path length at the standing
# posture, subject / source. The DEMAR parameters per muscle follow
# fes_sim.scenario.path_muscles.demar_parameters.
# The seed's four muscles stay in config/muscles.yaml.

source:
  model: OpenSim gait2392 (3DGaitModel2392), Thelen 2003 muscles
  file: opensim-org/opensim-models, Models/Gait2392_Simbody/gait2392_thelen2003muscle.osim
  citation: >-
    Delp SL, Loan JP, Hoy MG, Zajac FE, Topp EL, Rosen JM (1990) An interactive
    graphics-based model of the lower extremity to study orthopaedic surgical
    procedures. IEEE Trans Biomed Eng 37(8):757-767; knee: Yamaguchi GT, Zajac FE
    (1989) J Biomech 22:1-10; model CC BY 3.0.
  # Sum of the model's body masses (kg).
  mass_kg: 75.1646
  # hip_r location in the pelvis frame, z set to 0: the midpoint of the hip centres (m).
  hip_midpoint_m: [-0.0707, -0.0661, 0.0]
  # 2 x 0.0835, the hip centres' z in the pelvis frame (m).
  hip_width_m: 0.167
  # ankle_r location in the tibia frame: knee to ankle centre (m).
  tibia_length_m: 0.43
  # subtalar_r location in the talus frame: ankle centre to the calcaneus frame (m).
  talus_to_calcn_m: [-0.04877, -0.04195, 0.00792]
  # ankle_r rotation1 axis (ankle_angle_r, dorsiflexion positive) in the tibia frame (unit
  # vector); the talus frame is at ankle_r's location, tibia_length_m below the knee, with no
  # offset or rotation (ankle_r's tibia_r_offset and talus_r_offset frames). Used by
  # fes_sim.body.gait2392, the validation reference; fes_sim's own ankle is Human 36's.
  ankle_axis: [-0.10501355, -0.17402245, 0.97912632]
  # knee_r translation1 (x) and translation2 (y): tibia origin in the femur frame (m),
  # SimmSplines of knee_angle_r (rad, negative in flexion).
  knee_translation:
    x: {knots: [-2.0944, -1.74533, -1.39626, -1.0472, -0.698132, -0.349066, -0.174533, 0.197344,
        0.337395, 0.490178, 1.52146, 2.0944],
        values: [-0.0032, 0.00179, 0.00411, 0.0041, 0.00212, -0.001, -0.0031, -0.005227,
            -0.005435, -0.005574, -0.005435, -0.00525]}
    y: {knots: [-2.0944, -1.22173, -0.523599, -0.349066, -0.174533, 0.159149, 2.0944],
        values: [-0.4226, -0.4082, -0.399, -0.3976, -0.3966, -0.395264, -0.396]}

muscles:
  right_vasti:
    heads_n: {vas_lat_r: 1871, vas_med_r: 1294, vas_int_r: 1365}
    path_of: vas_lat_r
    max_isometric_force_n: 4530
    optimal_fibre_length_m: 0.084
    tendon_slack_length_m: 0.157
    pennation_at_optimal_rad: 0.08726646
    points:
      - {body: femur, location_m: [0.0048, -0.1854, 0.0349]}
      - {body: femur, location_m: [0.0269, -0.2591, 0.0409]}
      - {body: femur, location_m: [0.0361, -0.403, 0.0205],
         active_when: knee_angle, range_rad: [-2.61799, -1.21004]}
      - {body: femur, location_m: [0.0253, -0.4243, 0.0184],
         active_when: knee_angle, range_rad: [-2.61799, -1.92004]}
      - body: tibia
        moving_with: knee_angle
        x: {knots: [-2.0944, -1.99997, -1.5708, -1.45752, -1.39626, -1.0472, -0.698132, -0.526391,
            -0.349066, -0.174533, 0.0, 0.00017453, 0.00034907, 0.0279253, 0.0872665, 0.174533,
            2.0944],
            values: [0.0142897, 0.016703, 0.0262145, 0.0283623, 0.0294674, 0.0352709, 0.0408785,
                0.0437291, 0.0469704, 0.0518742, 0.0599557, 0.0599647, 0.0599738, 0.0614577,
                0.0650351, 0.0711867, 0.0583766]}
        y: {knots: [-2.0944, -1.99997, -1.5708, -1.45752, -1.39626, -1.0472, -0.698132, -0.526391,
            -0.349066, -0.174533, 0.0, 0.00017453, 0.00034907, 0.0279253, 0.0872665, 0.174533,
            2.0944],
            values: [0.0215318, 0.0218815, 0.0232362, 0.0234019, 0.0234371, 0.0230439, 0.0223842,
                0.0220151, 0.0216359, 0.0210971, 0.0195864, 0.0195842, 0.019582, 0.01919,
                0.018008, 0.0151073, -0.0653421]}
        z: {knots: [-2.0944, 2.0944],
            values: [0.0165, 0.0165]}
  right_rectus_femoris:
    heads_n: {rect_fem_r: 1169}
    path_of: rect_fem_r
    max_isometric_force_n: 1169
    optimal_fibre_length_m: 0.114
    tendon_slack_length_m: 0.31
    pennation_at_optimal_rad: 0.08726646
    points:
      - {body: pelvis, location_m: [-0.0295, -0.0311, 0.0968]}
      - {body: femur, location_m: [0.0334, -0.403, 0.0019],
         active_when: knee_angle, range_rad: [-2.61799, -1.45997]}
      - body: tibia
        moving_with: knee_angle
        x: {knots: [-2.0944, -1.99997, -1.5708, -1.45752, -1.39626, -1.0472, -0.698132, -0.526391,
            -0.349066, -0.174533, 0.0, 0.00017453, 0.00034907, 0.0279253, 0.0872665, 0.174533,
            2.0944],
            values: [0.0155805, 0.0179938, 0.0275081, 0.0296564, 0.0307615, 0.0365695, 0.0422074,
                0.0450902, 0.048391, 0.0534299, 0.0617576, 0.0617669, 0.0617762, 0.0633083,
                0.066994, 0.0733035, 0.0573481]}
        y: {knots: [-2.0944, -1.99997, -1.5708, -1.45752, -1.39626, -1.0472, -0.698132, -0.526391,
            -0.349066, -0.174533, 0.0, 0.00017453, 0.00034907, 0.0279253, 0.0872665, 0.174533,
            2.0944],
            values: [0.0234116, 0.0237613, 0.0251141, 0.0252795, 0.0253146, 0.0249184, 0.0242373,
                0.0238447, 0.0234197, 0.0227644, 0.020984, 0.0209814, 0.0209788, 0.0205225,
                0.0191754, 0.0159554, -0.0673774]}
        z: {knots: [-2.0944, 0.1745],
            values: [0.0014, 0.0014]}
  right_hamstrings:
    heads_n: {semimem_r: 1288, semiten_r: 410, bifemlh_r: 896}
    path_of: semimem_r
    max_isometric_force_n: 2594
    optimal_fibre_length_m: 0.08
    tendon_slack_length_m: 0.359
    pennation_at_optimal_rad: 0.26179939
    points:
      - {body: pelvis, location_m: [-0.1192, -0.09747, 0.07151]}
      - {body: tibia, location_m: [-0.0348, -0.03519, -0.01891],
         active_when: knee_angle, range_rad: [-0.558505, 0.174533]}
      - {body: tibia, location_m: [-0.027, -0.04771, -0.01957]}
  right_biceps_femoris_short:
    heads_n: {bifemsh_r: 804}
    path_of: bifemsh_r
    max_isometric_force_n: 804
    optimal_fibre_length_m: 0.173
    tendon_slack_length_m: 0.089
    pennation_at_optimal_rad: 0.40142573
    points:
      - {body: femur, location_m: [0.005, -0.2111, 0.0234]}
      - {body: tibia, location_m: [-0.0301, -0.036, 0.02943]}
      - {body: tibia, location_m: [-0.0234, -0.0563, 0.0343]}
  right_gluteus_maximus:
    heads_n: {glut_max1_r: 573, glut_max2_r: 819, glut_max3_r: 552}
    path_of: glut_max2_r
    max_isometric_force_n: 1944
    optimal_fibre_length_m: 0.147
    tendon_slack_length_m: 0.127
    pennation_at_optimal_rad: 0
    points:
      - {body: pelvis, location_m: [-0.1349, 0.0176, 0.0563]}
      - {body: pelvis, location_m: [-0.1376, -0.052, 0.0914]}
      - {body: femur, location_m: [-0.0426, -0.053, 0.0293]}
      - {body: femur, location_m: [-0.0156, -0.1016, 0.0419]}
  right_iliopsoas:
    heads_n: {psoas_r: 1113, iliacus_r: 1073}
    path_of: psoas_r
    max_isometric_force_n: 2186
    optimal_fibre_length_m: 0.1
    tendon_slack_length_m: 0.16
    pennation_at_optimal_rad: 0.13962634
    points:
      - {body: pelvis, location_m: [-0.0647, 0.0887, 0.0289]}
      - {body: pelvis, location_m: [-0.0238, -0.057, 0.0759]}
      - {body: pelvis, location_m: [-0.0288, -0.0805, 0.0816],
         active_when: hip_flexion, range_rad: [-1.5708, 0.785398]}
      - {body: femur, location_m: [0.0016, -0.0507, 0.0038]}
      - {body: femur, location_m: [-0.0188, -0.0597, 0.0104]}
  right_gastrocnemius:
    heads_n: {med_gas_r: 1558, lat_gas_r: 683}
    path_of: med_gas_r
    max_isometric_force_n: 2241
    optimal_fibre_length_m: 0.06
    tendon_slack_length_m: 0.39
    pennation_at_optimal_rad: 0.29670597
    points:
      - {body: femur, location_m: [-0.019, -0.3929, -0.0235]}
      - {body: femur, location_m: [-0.03, -0.4022, -0.0258],
         active_when: knee_angle, range_rad: [-0.785398, 0.174533]}
      - {body: calcn, location_m: [0.0, 0.031, -0.0053]}
  right_soleus:
    heads_n: {soleus_r: 3549}
    path_of: soleus_r
    max_isometric_force_n: 3549
    optimal_fibre_length_m: 0.05
    tendon_slack_length_m: 0.25
    pennation_at_optimal_rad: 0.43633231
    points:
      - {body: tibia, location_m: [-0.0024, -0.1533, 0.0071]}
      - {body: calcn, location_m: [0.0, 0.031, -0.0053]}
  right_tibialis_anterior:
    heads_n: {tib_ant_r: 905}
    path_of: tib_ant_r
    max_isometric_force_n: 905
    optimal_fibre_length_m: 0.098
    tendon_slack_length_m: 0.223
    pennation_at_optimal_rad: 0.08726646
    points:
      - {body: tibia, location_m: [0.0179, -0.1624, 0.0115]}
      - {body: tibia, location_m: [0.0329, -0.3951, -0.0177]}
      - {body: calcn, location_m: [0.1166, 0.0178, -0.0305]}
  left_vasti: {mirror_of: right_vasti}
  left_rectus_femoris: {mirror_of: right_rectus_femoris}
  left_hamstrings: {mirror_of: right_hamstrings}
  left_biceps_femoris_short: {mirror_of: right_biceps_femoris_short}
  left_gluteus_maximus: {mirror_of: right_gluteus_maximus}
  left_iliopsoas: {mirror_of: right_iliopsoas}
  left_gastrocnemius: {mirror_of: right_gastrocnemius}
  left_soleus: {mirror_of: right_soleus}
  left_tibialis_anterior: {mirror_of: right_tibialis_anterior}
