# Coordinator -> co-simulation participants, on fes/permit: how far simulated
# time may advance. A participant publishes its output stamped t only for
# t <= header.stamp; see docs/cosimulation.md for the protocol.

# ADVANCE: outputs up to header.stamp may be published.
uint8 ADVANCE=0
# RESET: every participant goes back to t_0 and publishes its initial output again.
uint8 RESET=1
# DONE: the run is over (end time reached, or a failure); participants exit.
uint8 DONE=2

# header.stamp: simulated time participants may advance to (s, sim clock);
# header.frame_id: the coordinator's node name.
std_msgs/Header header
# Run number: 0 at start, incremented by each reset (count, no unit).
uint32 epoch
# header.stamp as a step index: t = step * step_size (count, no unit).
uint64 step
# Exchange step of the run (s).
float64 step_size
# One of ADVANCE, RESET, DONE.
uint8 command
