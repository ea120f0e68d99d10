# State of each simulated muscle (DEMAR model). The arrays are parallel:
# entry i of every array belongs to muscle name[i].

# header.stamp: simulated time of the state (s, sim clock).
std_msgs/Header header

# Muscle name, e.g. right_quadriceps (name, no unit).
string[] name
# Contraction command u (1/s).
float64[] u
# Recruitment fraction alpha (1, in 0..1).
float64[] alpha
# Active stiffness of the contractile element k_c (N/m).
float64[] k_c
# Contractile force f_c (N).
float64[] f_c
# Relative length change of the contractile element eps_c, normalised by L_c0 (1).
float64[] eps_c
# Relative muscle length change eps = (L - L0) / L0 (1).
float64[] eps
# Muscle length L (m).
float64[] length
# Total muscle force, eq. 5 (N).
float64[] force
