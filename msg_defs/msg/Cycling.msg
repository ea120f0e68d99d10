# State of a ride (a rider on a crank, docs/cycling.md) at one exchange step
# boundary, from the body node. The crank angle theta is that of the right
# crank arm: 0 when it points at the right hip joint centre, growing in the
# pedalling direction. The torques, power and distance are the engine's
# (fes_sim.sim.cycling.RideResult); the per-muscle array crank_torque is
# parallel to name: entry i belongs to muscle name[i].

# header.stamp: simulated time of the state (s, sim clock).
std_msgs/Header header

# Crank angle theta (rad), unwrapped: it grows by 2 pi per turn.
float64 crank_angle
# Cadence, the crank's speed (rpm).
float64 cadence
# The muscles' torque about the crank (N m): q'^T tau with their joint torques
# tau, over the step that ends at the stamp (at its start).
float64 muscle_torque
# The load's torque on the crank (N m, negative when it resists): the
# ergometer's or the trike's at the stamp; the isokinetic motor's, which holds
# the cadence.
float64 load_torque
# The muscles' mean power over the step that ends at the stamp (W).
float64 power
# Distance covered since t = 0 (m): crank turns times the load's distance per turn.
float64 distance

# Muscle name, e.g. right_vasti (name, no unit).
string[] name
# Each muscle's share of muscle_torque (N m): its force times its moment arms
# dotted with dq/dtheta; they sum to muscle_torque.
float64[] crank_torque
