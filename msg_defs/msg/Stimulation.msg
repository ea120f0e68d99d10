# Stimulation setting for one or more channels (one channel drives one muscle).
# The setting of a channel holds until the next message that names it.
# The arrays are parallel: entry i of every array belongs to channel[i].

# header.stamp: simulated time from which the setting applies (s, sim clock).
std_msgs/Header header

# Muscle driven by each channel, e.g. right_quadriceps (name, no unit).
string[] channel
# Pulse width (s).
float64[] pulse_width
# Pulse intensity, i.e. current amplitude (A).
float64[] intensity
# Pulse frequency (Hz); 0 switches the channel off.
float64[] frequency
