# State of each simulated muscle, of any force model family (demar, ding2003,
# ding2007, hmed2018). The arrays from name to activation are parallel: entry i of
# each belongs to muscle name[i]. Every family fills every field; a field the
# family has no counterpart for is 0.

# header.stamp: simulated time of the state (s, sim clock).
std_msgs/Header header

# Muscle name, e.g. right_quadriceps (name, no unit).
string[] name
# Contraction command u (1/s). demar: u; ding2003, ding2007, hmed2018: 0.
float64[] u
# Recruitment-like factor of the latest pulse (1, in 0..1). demar: recruitment
# alpha; ding2003: 0; ding2007: pulse-width factor of A, 1 - exp(-(pw - pd0)/pdt);
# hmed2018: recruitment lambda.
float64[] alpha
# Active stiffness of the contractile element (N/m). demar: k_c; Ding families: 0.
float64[] k_c
# Contractile force (N). demar: F_c; ding2003, ding2007, hmed2018: the force F.
float64[] f_c
# Relative length change of the contractile element, normalised by L_c0 (1).
# demar: eps_c; Ding families: 0.
float64[] eps_c
# Relative muscle length change eps = (L - L0) / L0 (1).
float64[] eps
# Muscle length L (m).
float64[] length
# Total muscle force (N). demar: eq. 5; Ding families: F.
float64[] force
# Fraction of the rested maximal force the muscle can still produce (1; 1 = rested,
# always 1 without fatigue). demar: the fitness phi; Ding families: A (tau1 + tau2)
# over its rested value, the force eq. 2 tends to as CN grows.
float64[] fatigue
# Voluntary activation a held over the step ending at the stamp (1, in 0..1; 0 for a
# muscle without a voluntary drive): the EMG-driven activation of docs/emg.md, taken by
# every family (demar: the voluntary population a (1 - alpha); ding2003, ding2007,
# hmed2018: x + a (1 - x)).
float64[] activation

# Each family's own states, flattened: one entry per (muscle, state) pair, muscle
# after muscle in the order of name, each muscle's states in its family's order.
# demar: k_c (N/m), f_c (N), eps_c (1), phi (1, fitness); ding2003, ding2007,
# hmed2018: c_n (1, CN), s (1, pulse sum), f (N, F), a (N/s, A), km (1, Km),
# tau1 (s). The names and units are the same in every message of a run.
# Name "muscle/state", e.g. right_quadriceps/c_n (no unit).
string[] state_name
# Unit of each state, e.g. "1", "N", "N/s", "s", "N/m".
string[] state_unit
# Value of each state, in its unit.
float64[] state_value
