# Voluntary contraction from EMG: both knees held straight (isometric), the
# muscles driven by raw surface EMG of three bursts (30, 60 and 100 % MVC in
# the quadriceps, a little hamstring co-contraction), no stimulation. The EMG
# (config/voluntary_emg.csv, 2 kHz, mV) is synthetic, written by
# examples/make_voluntary_emg.py with a fixed seed; mvc is that script's MVC
# trial envelope. The right quadriceps is DEMAR (will acts through recruitment
# and chemical control), the left Ding 2003 (through its activation CN/(Km+CN));
# docs/emg.md gives the model and its parameters.
name: voluntary
description: >-
  Both knees held; raw EMG bursts at 30, 60 and 100 % MVC drive the
  quadriceps (DEMAR right, Ding 2003 left), with hamstring co-contraction.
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
    voluntary: {file: voluntary_emg.csv, signal: raw, mvc: 0.2647}   # mvc in mV
  right_hamstrings:
    type: hamstrings
    variant: new
    voluntary: {file: voluntary_emg.csv, signal: raw, mvc: 0.2647}
  left_quadriceps:
    type: quadriceps
    model: ding2003
    voluntary: {file: voluntary_emg.csv, signal: raw, mvc: 0.2647, emd_s: 0.04,
                gamma1: -0.96, gamma2: -0.96, shape_a: -1.5}    # the defaults, written out
