# A sweep over config/knee_extension.yaml (the seated dynamometer, right knee
# held): the held knee angle (rad) times the vasti's maximal force (N), eight
# cases of 1 s each. `fes-sim sweep config/sweep_knee_extension.yaml -o
# knee.parquet` writes one row per case (docs/sweep.md).
description: Knee-extension torque against knee angle and vasti strength.
scenario: knee_extension.yaml
grid:
  body.joint_angles_rad.right_knee: [0.0, 0.5, 1.0, 1.5]     # rad
  muscles.right_vasti.params.f_m: [3000.0, 5000.0]           # N
metrics:
  peak_torque: {signal: torque, joint: right_knee, reduce: min}        # N m, extension < 0
  peak_force: {signal: force, muscle: right_vasti, reduce: max}        # N
  final_fatigue: {signal: fatigue, muscle: right_vasti, reduce: last}  # 1
duration: 1.0            # s
