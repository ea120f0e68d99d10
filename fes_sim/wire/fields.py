"""The fields of the messages fes_sim publishes, in message order: defined once.

The muscle kernel fills its signals in :data:`MUSCLE_SIGNALS` order, the nodes
lay their outgoing CDR out with these names, and the recording reader decodes
by them; ``test/unit/test_wire_fields.py`` checks them against the ``.msg``
files. Units are in the message definitions (msg_defs/msg/*.msg).
"""

# fes_sim_msgs/msg/MuscleStates: the float64[] fields after header and name, one entry
# per muscle each.
MUSCLE_SIGNALS = ('u', 'alpha', 'k_c', 'f_c', 'eps_c', 'eps', 'length', 'force', 'fatigue',
                  'activation')
# fes_sim_msgs/msg/MuscleStates after MUSCLE_SIGNALS: each family's own states, one entry
# per (muscle, state) pair each: string[] name ("muscle/state"), string[] unit, float64[]
# value. Names and units are constant over a run; only the values change.
MODEL_STATE_NAME, MODEL_STATE_UNIT, MODEL_STATE_VALUE = 'state_name', 'state_unit', 'state_value'
# sensor_msgs/msg/JointState, after header and name.
JOINT_SIGNALS = ('position', 'velocity', 'effort')
# fes_sim_msgs/msg/Stimulation, after header and channel.
STIMULATION_SIGNALS = ('pulse_width', 'intensity', 'frequency')
# fes_sim_msgs/msg/Cycling (a ride, docs/cycling.md): the float64 fields after header, then
# string[] name and the per-muscle float64[] CYCLING_MUSCLE_SIGNAL.
CYCLING_SCALARS = ('crank_angle', 'cadence', 'muscle_torque', 'load_torque', 'power',
                   'distance')
CYCLING_MUSCLE_SIGNAL = 'crank_torque'


def model_state_label(muscle: str, state: str) -> str:
    """Return the ``state_name`` entry of a muscle's own state: ``muscle/state``."""
    return f'{muscle}/{state}'


def split_model_state_label(label: str) -> tuple[str, str]:
    """(muscle, state) of a ``state_name`` entry; ValueError if it has no '/'."""
    muscle, sep, state = label.rpartition('/')
    if not sep or not muscle or not state:
        raise ValueError(f'model state name {label!r} is not "muscle/state"')
    return muscle, state
