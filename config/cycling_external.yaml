# FES cycling driven from outside: the ride of cycling.yaml on an ergometer, with no
# internal protocol. The muscles take whatever a controller publishes on fes/stimulation
# (free-running: held from the next step boundary, off after 0.2 s of silence); a
# free-running scenario runs at real time. examples/cycling_controller.py reads the crank
# from joint_states and holds a cadence with the shipped crank-angle pattern:
#
#   fes-sim run config/cycling_external.yaml --output ride.mcap \
#       --set muscles.wait_for_publishers=[cycling_controller] \
#       --set recorder.wait_for_publishers=[cycling_controller]
#   python examples/cycling_controller.py --ros-args -p target_rpm:=45.0
#
# docs/cycling.md.
name: cycling_external
description: >-
  Recumbent rider on an ergometer, no internal protocol: an outside controller drives the
  eight channels by crank angle (free-running, 0.2 s timeout).
duration: 30.0           # s
step: 1.0e-3             # s
body:
  passive:
    damping_n_m_s_per_rad: 0.27
    knee_ligament: true
geometry: lower_limb.yaml
cycling:
  setup: recumbent_trike
  start_angle_deg: 0.0
  start_cadence_rpm: 40.0
  load: {type: ergometer}
muscles:
  right_vasti: {variant: new}
  right_rectus_femoris: {variant: new}
  right_hamstrings: {variant: new}
  right_gluteus_maximus: {variant: new}
  left_vasti: {variant: new}
  left_rectus_femoris: {variant: new}
  left_hamstrings: {variant: new}
  left_gluteus_maximus: {variant: new}
stimulation: []
external:
  stimulator: false        # no internal protocol
  mode: free_running       # zero-order hold of the latest command of any node
  source: cycling_controller   # node name of examples/cycling_controller.py
  timeout: 0.2             # s, simulated: a silent channel is switched off after this
