# Raw EMG of one or more muscles, as an EMG amplifier's driver node publishes it: one
# block of consecutive samples per muscle, every block of a message the same length and
# at the same sampling rate (typically blocks at 50-100 Hz of samples at 1-2 kHz).

# header.stamp: time of the first sample of each block (s; sim clock in a fes_sim run).
std_msgs/Header header

# Muscle of each block, e.g. right_quadriceps (name, no unit).
string[] name
# Sampling rate of every block (Hz).
float64 sampling_rate
# Index of each block's first sample, counted from the amplifier's first sample (1;
# 0 in the first message): consecutive messages continue it, so a gap, a repeat or a
# message out of order shows.
uint64 first_sample
# Samples per muscle in this message (1).
uint32 samples_per_muscle
# The samples, in the amplifier's unit (V or mV): name.size() blocks of
# samples_per_muscle samples, muscle after muscle in the order of name. Sample j of a
# block is at header.stamp + j / sampling_rate.
float64[] samples
