"""Topic names of the co-simulation, and the float64[] fields of its messages.

Topic names are relative (a namespace moves the whole simulation), except
``/clock``, which ``use_sim_time`` nodes read under that absolute name, and
tf's.
"""

from fes_sim.wire.fields import JOINT_SIGNALS, MUSCLE_SIGNALS, STIMULATION_SIGNALS

TOPIC_JOINT_STATES = 'joint_states'
TOPIC_MUSCLE_STATES = 'fes/muscle_states'
TOPIC_STIMULATION = 'fes/stimulation'
TOPIC_PERMIT = 'fes/permit'
TOPIC_ACK = 'fes/ack'
TOPIC_CLOCK = '/clock'
TOPIC_DIAGNOSTICS = 'diagnostics'
TOPIC_RUN_STATE = 'fes/run_state'
# The evoked EMG (scenario m_wave): waveform blocks, and each step's latest pulse amplitude.
TOPIC_MWAVE = 'fes/mwave'
TOPIC_MWAVE_P2P = 'fes/mwave/p2p'
TOPIC_ROBOT_DESCRIPTION = 'robot_description'
# The floor's wrench on each foot (geometry_msgs/WrenchStamped in the foot's frame).
TOPIC_CONTACT_FEET = {'right': 'fes/contact/right_foot', 'left': 'fes/contact/left_foot'}
# A ride's state (fes_sim_msgs/Cycling) and the IMU on its right crank arm (sensor_msgs/Imu).
TOPIC_CYCLING = 'fes/cycling'
TOPIC_PEDAL_IMU = 'fes/pedal_imu'
# tf's topics are absolute by convention (tf2_ros): viewers look for them there.
TOPIC_TF = '/tf'
TOPIC_TF_STATIC = '/tf_static'

# The float64[] fields of fes_sim_msgs/MuscleStates, in message order.
MUSCLE_FIELDS = MUSCLE_SIGNALS
# The float64[] fields of sensor_msgs/JointState, in message order.
JOINT_FIELDS = JOINT_SIGNALS
# The float64[] fields of fes_sim_msgs/Stimulation (after string[] channel), in message order.
STIMULATION_FIELDS = STIMULATION_SIGNALS
