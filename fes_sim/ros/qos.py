"""The QoS profiles of the co-simulation's topics."""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from fes_sim.sim.lockstep.step_time import DEFAULT_WINDOW


def reliable(depth: int, latched: bool = False) -> QoSProfile:
    """Keep-last ``depth``, reliable; transient local if ``latched``, else volatile."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched
                      else DurabilityPolicy.VOLATILE)


# Lockstep data: reliable, and deep enough to hold every message in flight
# (at most the coordinator's window plus a few steps; window <= MAX_WINDOW).
MAX_WINDOW = DEFAULT_WINDOW
LOCKSTEP_QOS = reliable(2 * MAX_WINDOW)
CONTROL_QOS = reliable(100)
# /clock: deep like the lockstep data, so that a subscriber that lags (the recorder on a
# loaded machine) still gets every tick (keep-last 1 overwrote unacknowledged ones).
CLOCK_QOS = reliable(LOCKSTEP_QOS.depth)
LATCHED_QOS = reliable(1, latched=True)
# The run's state: a node that joins late gets the latest states (transient local);
# deeper than one, so that a quick succession (starting, running) reaches every
# matched subscriber whole.
RUN_STATE_QOS = reliable(10, latched=True)
# /tf gates no step, so nothing holds the run until a subscriber has matched it:
# transient local lets a subscription the body's writer matched late (discovery
# is not symmetric) still get the last LOCKSTEP_QOS.depth transforms. tf2 and
# viewers subscribe volatile, which a transient-local publisher serves too.
TF_QOS = reliable(LOCKSTEP_QOS.depth, latched=True)
# An EMG amplifier's topic (fes_sim_msgs/Emg, free-running): reliable, volatile, deep
# enough for 2.5 s of blocks at 100 Hz [chosen: a subscriber busy for a second loses none].
EMG_QOS = reliable(256)
