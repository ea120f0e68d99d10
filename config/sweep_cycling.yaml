# A sweep over config/cycling_isokinetic.yaml (60 rpm motor): the quadriceps window's start
# swept from 10 to 70 deg of our crank angle (the EMA team's 40 deg in the middle), each
# window 100 deg wide, the left leg's half a turn later; the muscles' mean power per case,
# 20 s each. `fes-sim sweep config/sweep_cycling.yaml -o quadriceps.parquet` writes one row
# per case (docs/cycling.md, docs/sweep.md).
description: The muscles' mean power at 60 rpm against the quadriceps window's start.
scenario: cycling_isokinetic.yaml
cases:
  - {stimulation.0.windows.right_vasti: [10, 110], stimulation.0.windows.right_rectus_femoris: [10, 110],
     stimulation.0.windows.left_vasti: [190, 290], stimulation.0.windows.left_rectus_femoris: [190, 290]}
  - {stimulation.0.windows.right_vasti: [25, 125], stimulation.0.windows.right_rectus_femoris: [25, 125],
     stimulation.0.windows.left_vasti: [205, 305], stimulation.0.windows.left_rectus_femoris: [205, 305]}
  - {stimulation.0.windows.right_vasti: [40, 140], stimulation.0.windows.right_rectus_femoris: [40, 140],
     stimulation.0.windows.left_vasti: [220, 320], stimulation.0.windows.left_rectus_femoris: [220, 320]}
  - {stimulation.0.windows.right_vasti: [55, 155], stimulation.0.windows.right_rectus_femoris: [55, 155],
     stimulation.0.windows.left_vasti: [235, 335], stimulation.0.windows.left_rectus_femoris: [235, 335]}
  - {stimulation.0.windows.right_vasti: [70, 170], stimulation.0.windows.right_rectus_femoris: [70, 170],
     stimulation.0.windows.left_vasti: [250, 350], stimulation.0.windows.left_rectus_femoris: [250, 350]}
metrics:
  mean_power: {signal: power, reduce: mean}                 # W, the muscles'
  peak_crank_torque: {signal: crank_torque, reduce: max}    # N m, the muscles'
  right_vasti_peak_force: {signal: force, muscle: right_vasti, reduce: max}   # N
duration: 20.0           # s
