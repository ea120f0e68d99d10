# config/voluntary.yaml with the EMG from a topic instead of its file: the muscles
# take fes_sim_msgs/Emg on `emg`, as an EMG amplifier's driver node publishes it
# (examples/emg_amplifier.py sends config/voluntary_emg.csv so). Co-simulation only
# (fes-sim run); docs/emg.md, "EMG from a topic".
name: voluntary_topic
description: >-
  Both knees held; raw EMG on the topic emg (fes_sim_msgs/Emg) drives the
  quadriceps (DEMAR right, Ding 2003 left) and the right hamstrings.
duration: 6.0            # s
step: 1.0e-3             # s
body:
  posture: standing
  free_joints: []
geometry: muscles.yaml
muscles:
  right_quadriceps:
    type: quadriceps
    variant: new
    voluntary: {topic: emg, signal: raw, mvc: 0.2647}   # mvc in mV, the amplifier's unit
  right_hamstrings:
    type: hamstrings
    variant: new
    voluntary: {topic: emg, signal: raw, mvc: 0.2647}
  left_quadriceps:
    type: quadriceps
    model: ding2003
    voluntary: {topic: emg, signal: raw, mvc: 0.2647, emd_s: 0.04,
                gamma1: -0.96, gamma2: -0.96, shape_a: -1.5}
