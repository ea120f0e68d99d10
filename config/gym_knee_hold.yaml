# The scenario of the Gymnasium task fes_sim/KneeHold-v0 (docs/gym.md):
# seated, thighs horizontal, the right shank hanging (knee flexed 90 deg) and
# free; the right quadriceps (vasti, rectus femoris) and hamstrings, fatigue on,
# driven by a controller only (no internal protocol), for two minutes. In the
# environment the agent sets their intensity every 20 ms to hold the knee
# against fatigue; in the co-simulation a policy behind the controller node
# does, free-running at real time (a copy of this file with
# `external.mode: lockstep` gives the environment's numbers exactly, docs/gym.md):
#
#   fes-sim run config/gym_knee_hold.yaml --controller \
#     --set controller.policy=fes_sim.gym.policy:PidPolicy \
#     --set controller.task=fes_sim/KneeHold-v0
name: gym_knee_hold
description: >-
  Seated, right knee free from hanging, held for two minutes; right quadriceps
  and hamstrings with fatigue, driven by an external controller.
duration: 120.0          # s, one episode
step: 1.0e-3             # s, exchange step
body:
  posture: seated
  free_joints: [right_knee]
  passive:
    damping_n_m_s_per_rad: 0.3
    knee_ligament: true
geometry: lower_limb.yaml
muscles:
  right_vasti: {variant: new, fatigue: true}
  right_rectus_femoris: {variant: new, fatigue: true}
  right_hamstrings: {variant: new, fatigue: true}
external:
  stimulator: false        # no internal protocol
  mode: free_running       # the controller's latest command held (lockstep: docs/gym.md)
  source: controller
  timeout: 0.2             # s, simulated: a silent channel is switched off after this
