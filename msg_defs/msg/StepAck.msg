# Co-simulation participant -> coordinator, on fes/ack. Regular outputs
# (joint_states, fes/muscle_states, fes/stimulation) already tell the
# coordinator how far each participant got; this message carries what they
# cannot: readiness at the start of a run, progress of participants that
# publish no output (a recorder), completion and failures.

# READY: the participant holds every input of `step` (sent at t_0 of each run).
uint8 READY=0
# PROGRESS: the participant has dealt with every input up to `step`.
uint8 PROGRESS=1
# DONE: the participant received the coordinator's DONE and is exiting.
uint8 DONE=2
# ERROR: the participant failed and holds; `message` says why.
uint8 ERROR=3
# WAITING: the participant is up (its code loaded and compiled) at t_0 of `step`
# but not ready yet; `message` says what it waits for, reasons joined by "; ".
uint8 WAITING=4

# header.stamp: simulated time of `step` (s, sim clock);
# header.frame_id: the participant's node name.
std_msgs/Header header
# Run number this acknowledgement belongs to (count, no unit).
uint32 epoch
# Step index of header.stamp (count, no unit).
uint64 step
# One of READY, PROGRESS, DONE, ERROR, WAITING.
uint8 kind
# ERROR: the reason, naming the input or signal at fault; WAITING: what the
# participant waits for (text, no unit).
string message
