"""The float64[] fields of the messages fes_sim publishes, in message order: defined once.

The muscle kernel fills its signals in :data:`MUSCLE_SIGNALS` order, the nodes
lay their outgoing CDR out with these names, and the recording reader decodes
by them; ``test/unit/test_wire_fields.py`` checks them against the ``.msg``
files. Units are in the message definitions (msg_defs/msg/*.msg).
"""

# fes_sim_msgs/msg/MuscleStates, after header and name.
MUSCLE_SIGNALS = ('u', 'alpha', 'k_c', 'f_c', 'eps_c', 'eps', 'length', 'force')
# sensor_msgs/msg/JointState, after header and name.
JOINT_SIGNALS = ('position', 'velocity', 'effort')
# fes_sim_msgs/msg/Stimulation, after header and channel.
STIMULATION_SIGNALS = ('pulse_width', 'intensity', 'frequency')
