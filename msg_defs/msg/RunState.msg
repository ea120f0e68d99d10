# The state of a co-simulation run, published by the coordinator on fes/run_state
# whenever it changes (reliable, transient local: a node that joins late gets
# the current state). An external node learns here that the run has started
# or is over.

# Waiting for every participant to be ready at t_0 (also after a reset).
string STARTING="starting"
# Simulated time advances.
string RUNNING="running"
# Paused by fes/pause (or start_paused); fes/resume goes on.
string PAUSED="paused"
# The run reached its end time.
string FINISHED="finished"
# The run ended early: a participant failed, it did not start, or it was stopped.
string FAILED="failed"

# header.stamp: simulated time of the change (s, sim clock);
# header.frame_id: the coordinator's node name.
std_msgs/Header header
# One of the constants above.
string state
# FAILED: why (text, no unit); empty otherwise.
string message
