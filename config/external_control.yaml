# External closed-loop control: the internal stimulator is off and the muscles
# take whatever a controller publishes on fes/stimulation, held from the next
# step boundary on (free-running), switched off when a channel's latest command
# is older than the timeout. Any ROS 2 node can connect at any time; a
# free-running scenario runs at real time unless --realtime-factor says otherwise:
#
#   fes-sim run config/external_control.yaml
#   .venv/lib/fes_sim/pid_controller --ros-args -p scenario:=config/external_control.yaml
#
# (or `fes-sim run ... --controller` to start the example PID controller too;
# examples/my_controller.py is a minimal controller to copy).
name: external_control
description: >-
  Standing, right knee free, left knee held; no internal protocol: an
  external controller drives the four channels (free-running, 0.2 s timeout).
duration: 10.0           # s
step: 1.0e-3             # s, exchange step
body:
  posture: standing
  free_joints: [right_knee]
  passive:
    damping_n_m_s_per_rad: 0.3
    knee_ligament: true
geometry: muscles.yaml
muscles:
  right_quadriceps: {type: quadriceps, variant: new}
  right_hamstrings: {type: hamstrings, variant: new}
  left_quadriceps: {type: quadriceps, variant: new}
  left_hamstrings: {type: hamstrings, variant: new}
external:
  stimulator: false        # no internal protocol
  mode: free_running       # zero-order hold of the latest command of any node
  source: controller       # node name of the example controller
  timeout: 0.2             # s, simulated: a silent channel is switched off after this
