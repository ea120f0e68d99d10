"""The one CDR codec (fes_sim.wire): a MessageLayout of any order of kinds (no rclpy).

The reference serializer is rosbags' (its typestore builds the message from
.msg text), so strings and arrays after float64[] arrays, empty arrays and
unaligned strings are checked against bytes fes_sim did not write.
"""

from pathlib import Path

import numpy as np
import pytest

from fes_sim.wire.fields import MUSCLE_SIGNALS
from fes_sim.wire.layout import decode_message, encode_message, layout_of, MessageLayout
from fes_sim.wire.messages import (CLOCK_FIELDS, clock_layout, clock_of_cdr, decode_stamped,
                                   encode_stamped, HEADER_FIELDS, header_of_cdr, MESSAGE_FIELDS,
                                   stamped_layout, STEP_ACK_FIELDS, STEP_PERMIT_FIELDS,
                                   transform_header_of_cdr)
from fes_sim.wire.primitives import FLOAT64, FLOATS, STRING, STRINGS, UINT32, UINT64, UINT8

typesys = pytest.importorskip('rosbags.typesys')

# MuscleStates: per-muscle signals (fatigue last), then the model states: the
# strings are constant over a run, so they are part of the layout.
NEXT_TYPE = 'fes_sim_test/msg/MuscleStatesNext'
NEXT_MSG = '\n'.join(['std_msgs/Header header', 'string[] name']
                     + [f'float64[] {s}' for s in MUSCLE_SIGNALS]
                     + ['string[] state_name', 'string[] state_unit',
                        'float64[] state_value']) + '\n'
NEXT_FIELDS = HEADER_FIELDS + (('name', STRINGS),) + tuple(
    (s, FLOATS) for s in MUSCLE_SIGNALS) + (
    ('state_name', STRINGS), ('state_unit', STRINGS), ('state_value', FLOATS))
assert NEXT_FIELDS == MESSAGE_FIELDS['fes_sim_msgs/msg/MuscleStates']
FLOAT_FIELDS = tuple(f for f, kind in NEXT_FIELDS if kind == FLOATS)

CASES = [
    # frame_id, muscle names, state names, state units, number of state values
    ('', ('vastus',), ('a',), ('1',), 1),
    ('muscles', ('right_quadriceps', 'hams', 'q'), ('fatigue_a', 'tau_fat'), ('1', 's'), 2),
    ('x', ('m',), (), (), 0),           # empty string[] and float64[] after the arrays
    ('abc', (), ('s1', 's22', 's333'), ('N', 'm', 'N/m'), 3),
]


@pytest.fixture(scope='module')
def typestore():
    store = typesys.get_typestore(typesys.Stores.ROS2_JAZZY)
    store.register(typesys.get_types_from_msg(NEXT_MSG, NEXT_TYPE))
    return store


def constants(frame_id, names, state_name, state_unit, n_state):
    return {'header.frame_id': frame_id, 'name': names, 'state_name': state_name,
            'state_unit': state_unit, 'state_value': n_state, 'fatigue': len(names),
            **{s: len(names) for s in MUSCLE_SIGNALS}}


def values_of(layout, k):
    """Field -> distinct numbers for message k."""
    return {f: np.arange(layout.lengths[f], dtype=np.float64) + 100.0 * i + 0.25 * k
            for i, f in enumerate(FLOAT_FIELDS)}


def reference(typestore, frame_id, names, state_name, state_unit, sec, nanosec, values):
    types = typestore.types
    header = types['std_msgs/msg/Header'](
        stamp=types['builtin_interfaces/msg/Time'](sec=sec, nanosec=nanosec), frame_id=frame_id)
    msg = types[NEXT_TYPE](header=header, name=list(names), state_name=list(state_name),
                           state_unit=list(state_unit), **values)
    return bytes(typestore.serialize_cdr(msg, NEXT_TYPE)), msg


@pytest.mark.parametrize('case', CASES)
def test_layout_with_strings_after_arrays_is_the_reference_serialization(typestore, case):
    frame_id, names, state_name, state_unit, n_state = case
    layout = MessageLayout(NEXT_FIELDS, constants(*case))
    assert layout.strings == {'header.frame_id': frame_id, 'name': names,
                              'state_name': state_name, 'state_unit': state_unit}
    values = values_of(layout, 1)
    for f, v in values.items():
        layout.view(f)[:] = v
    ours = layout.stamped(7, 123_456_789)
    theirs, msg = reference(typestore, frame_id, names, state_name, state_unit, 7, 123_456_789,
                            values)
    # Encode: the reference's bytes (padding is zero in both), read back by it.
    assert ours == theirs
    got = typestore.deserialize_cdr(ours, NEXT_TYPE)
    assert list(got.state_name) == list(state_name) and list(got.state_unit) == list(state_unit)
    assert np.array_equal(got.state_value, values['state_value'])
    # The general encoder gives the same bytes.
    message = {'header.stamp.sec': 7, 'header.stamp.nanosec': 123_456_789, **layout.strings,
               **values}
    assert encode_message(message, NEXT_FIELDS) == ours
    # Match and read in place, one message.
    assert layout.matches(theirs)
    sec, nanosec, block = layout.read_stamped(theirs, MUSCLE_SIGNALS)
    assert (sec, nanosec) == (7, 123_456_789)
    assert np.array_equal(block, np.array([values[s] for s in MUSCLE_SIGNALS]).reshape(
        len(MUSCLE_SIGNALS), len(names)))
    for f in FLOAT_FIELDS:
        assert np.array_equal(layout.read(theirs, f), values[f])
    # Decode one message; the layout read from it is this layout.
    decoded = decode_message(theirs, NEXT_FIELDS)
    assert decoded['state_name'] == state_name and decoded['state_unit'] == state_unit
    assert np.array_equal(decoded['state_value'], values['state_value'])
    read = layout_of(theirs, NEXT_FIELDS)
    assert read.constants == layout.constants and read.offsets == layout.offsets
    assert read.matches(ours) and read.size == len(ours)
    assert layout.verify(theirs, values, (7, 123_456_789)) is None


@pytest.mark.parametrize('case', CASES)
def test_stacked_messages_match_and_decode_at_once(typestore, case):
    frame_id, names, state_name, state_unit, n_state = case
    layout = MessageLayout(NEXT_FIELDS, constants(*case))
    messages = []
    for k in range(5):
        theirs, _ = reference(typestore, frame_id, names, state_name, state_unit, k, 10 * k,
                              values_of(layout, k))
        messages.append(theirs)
    rows = np.frombuffer(b''.join(messages), dtype=np.uint8).reshape(5, -1).copy()
    # Padding bytes may hold anything: still this layout.
    if layout.padding:
        a, b = layout.padding[-1]
        rows[:, a:b] = 0xAB
    assert layout.match_rows(rows).all()
    scalars, arrays = layout.decode_rows(rows)
    assert scalars['header.stamp.sec'].tolist() == list(range(5))
    assert scalars['header.stamp.nanosec'].tolist() == [10 * k for k in range(5)]
    for f in FLOAT_FIELDS:
        assert np.array_equal(arrays[f], np.array([values_of(layout, k)[f] for k in range(5)])
                              .reshape(5, layout.lengths[f]))
    # Another state name of the same length is another layout.
    if state_name:
        renamed = ('z' + state_name[0][1:],) + state_name[1:]
        theirs, _ = reference(typestore, frame_id, names, renamed, state_unit, 2, 20,
                              values_of(layout, 2))
        other = rows.copy()
        other[2] = np.frombuffer(theirs, dtype=np.uint8)
        assert layout.match_rows(other).tolist() == [True, True, False, True, True]
        assert not layout.matches(theirs)
        assert layout_of(theirs, NEXT_FIELDS).strings['state_name'] == renamed


def test_a_changed_constant_byte_is_never_matched():
    """Every byte that defines the layout is compared in full, not only its low bit."""
    layout = MessageLayout(NEXT_FIELDS, constants(*CASES[1]))
    data = bytes(layout.template)
    varying = np.zeros(layout.size, dtype=bool)
    for f, at in layout.offsets.items():
        varying[at:at + 8 * layout.lengths[f]] = True
    for at in layout.scalar_offsets.values():
        varying[at:at + 4] = True
    padding = np.zeros(layout.size, dtype=bool)
    for a, b in layout.padding:
        padding[a:b] = True
    for i in range(layout.size):
        changed = bytearray(data)
        changed[i] ^= 0x02
        expected = bool(varying[i] or padding[i])
        assert layout.matches(bytes(changed)) == expected, i
        rows = np.frombuffer(bytes(changed), dtype=np.uint8).reshape(1, -1)
        assert layout.match_rows(rows)[0] == (expected or i in (2, 3)), i


def test_numbers_in_any_order_and_constant_numbers():
    """Scalars between strings and arrays; a constant number is part of the layout."""
    fields = (('count', UINT32), ('a', STRING), ('x', FLOAT64), ('b', STRING),
              ('v', FLOATS), ('k', UINT8), ('s', STRINGS), ('big', UINT64))
    layout = MessageLayout(fields, {'count': 3, 'a': 'abc', 'b': 'de', 'v': 2,
                                    's': ('p', 'qq')})
    assert set(layout.scalar_offsets) == {'x', 'k', 'big'}
    values = {'count': 3, 'a': 'abc', 'x': 2.5, 'b': 'de', 'v': [1.0, -1.0], 'k': 7,
              's': ('p', 'qq'), 'big': 2 ** 40 + 1}
    data = encode_message(values, fields)
    assert len(data) == layout.size and layout.matches(data)
    decoded = decode_message(data, fields)
    assert {f: decoded[f] for f in ('count', 'a', 'x', 'b', 'k', 's', 'big')} == {
        f: values[f] for f in ('count', 'a', 'x', 'b', 'k', 's', 'big')}
    scalars, arrays = layout.decode_rows(np.frombuffer(data, np.uint8).reshape(1, -1))
    assert scalars['x'].tolist() == [2.5] and scalars['big'].tolist() == [2 ** 40 + 1]
    assert arrays['v'].tolist() == [[1.0, -1.0]]
    assert not layout.matches(encode_message({**values, 'count': 4}, fields))


def test_bad_specs_and_payloads_name_the_field():
    with pytest.raises(ValueError, match='field v has a negative length'):
        MessageLayout((('v', FLOATS),), {'v': -1})
    with pytest.raises(ValueError, match="field q: unsupported kind 'int16'"):
        MessageLayout((('q', 'int16'),))
    data = encode_message({'state_name': ('a', 'b')}, NEXT_FIELDS)
    with pytest.raises(ValueError, match=r'field state_name\[1\]: truncated'):
        decode_message(data[:data.rindex(b'b\x00') + 1], NEXT_FIELDS)
    with pytest.raises(ValueError, match=r'field state_name\[1\]: expected a string'):
        encode_message({'state_name': ('a', 3)}, NEXT_FIELDS)
    with pytest.raises(ValueError, match='no std_msgs/Header stamp'):
        MessageLayout(MESSAGE_FIELDS['rosgraph_msgs/msg/Clock']).set_stamp(1, 2)


MSG_DIR = Path(__file__).resolve().parents[2] / 'msg_defs' / 'msg'


@pytest.fixture(scope='module')
def fes_typestore(typestore):
    """Return the reference typestore with fes_sim_msgs' own messages registered."""
    for name in ('StepAck', 'StepPermit', 'Stimulation'):
        typestore.register(typesys.get_types_from_msg(
            (MSG_DIR / f'{name}.msg').read_text(encoding='utf-8'), f'fes_sim_msgs/msg/{name}'))
    return typestore


def header(types, sec, nanosec, frame_id):
    return types['std_msgs/msg/Header'](
        stamp=types['builtin_interfaces/msg/Time'](sec=sec, nanosec=nanosec), frame_id=frame_id)


@pytest.mark.parametrize('little_endian', [True, False])
def test_every_payload_decodes_in_either_byte_order(typestore, little_endian):
    """The one decoder reads what the reference serializer writes, little or big endian."""
    frame_id, names, state_name, state_unit, _ = CASES[1]
    layout = MessageLayout(NEXT_FIELDS, constants(*CASES[1]))
    values = values_of(layout, 3)
    _, msg = reference(typestore, frame_id, names, state_name, state_unit, -4, 999, values)
    data = bytes(typestore.serialize_cdr(msg, NEXT_TYPE, little_endian=little_endian))
    assert data[1] == (1 if little_endian else 0)
    decoded = decode_message(data, NEXT_FIELDS)
    assert (decoded['header.stamp.sec'], decoded['header.stamp.nanosec']) == (-4, 999)
    assert decoded['name'] == names and decoded['state_unit'] == state_unit
    for f in FLOAT_FIELDS:
        assert np.array_equal(decoded[f], values[f]) and decoded[f].dtype == np.float64
    assert header_of_cdr(data) == (-4, 999, frame_id)
    # A layout is little endian: a big-endian payload has none (decoded one by one).
    read = layout_of(data, NEXT_FIELDS)
    assert (read is not None) == little_endian
    if read is not None:
        assert read.constants == layout.constants


@pytest.mark.parametrize('little_endian', [True, False])
def test_clock_tf_and_control_headers_are_read_in_either_byte_order(fes_typestore,
                                                                    little_endian):
    types = fes_typestore.types

    def cdr_of(msg, type_name):
        return bytes(fes_typestore.serialize_cdr(msg, type_name, little_endian=little_endian))

    time = types['builtin_interfaces/msg/Time']
    clock = cdr_of(types['rosgraph_msgs/msg/Clock'](clock=time(sec=-1, nanosec=5)),
                   'rosgraph_msgs/msg/Clock')
    assert clock_of_cdr(clock) == (-1, 5)
    vector, quaternion = types['geometry_msgs/msg/Vector3'], types['geometry_msgs/msg/Quaternion']
    transform = types['geometry_msgs/msg/TransformStamped'](
        header=header(types, 2, 7, 'world'), child_frame_id='pelvis',
        transform=types['geometry_msgs/msg/Transform'](
            translation=vector(x=1.0, y=2.0, z=3.0),
            rotation=quaternion(x=0.0, y=0.0, z=0.0, w=1.0)))
    tf_type = 'tf2_msgs/msg/TFMessage'
    assert transform_header_of_cdr(cdr_of(types[tf_type](transforms=[transform]), tf_type)) == \
        (2, 7, 'world')
    assert transform_header_of_cdr(cdr_of(types[tf_type](transforms=[]), tf_type)) is None
    ack = types['fes_sim_msgs/msg/StepAck'](header=header(types, 3, 4, 'muscles'), epoch=2,
                                            step=2 ** 40 + 1, kind=4, message='waiting')
    got = decode_stamped(STEP_ACK_FIELDS, cdr_of(ack, 'fes_sim_msgs/msg/StepAck'))
    assert (got.frame_id, got.sec, got.nanosec, got.epoch, got.step, got.kind, got.message) == \
        ('muscles', 3, 4, 2, 2 ** 40 + 1, 4, 'waiting')
    permit = types['fes_sim_msgs/msg/StepPermit'](header=header(types, 0, 0, 'coordinator'),
                                                  epoch=1, step=64, step_size=1e-3, command=2)
    got = decode_stamped(STEP_PERMIT_FIELDS, cdr_of(permit, 'fes_sim_msgs/msg/StepPermit'))
    assert (got.frame_id, got.step, got.step_size, got.command) == ('coordinator', 64, 1e-3, 2)


CUT = b'\x00\x01\x00\x00' + bytes(8) + b'\x05\x00\x00\x00ab'   # frame_id cut after 2 of 5


@pytest.mark.parametrize('read, data', [
    (header_of_cdr, b''), (header_of_cdr, b'\x00\x01\x00'), (header_of_cdr, CUT),
    (header_of_cdr, b'\x00\x02\x00\x00' + bytes(12)),        # not plain CDR
    (clock_of_cdr, b'\x00\x01\x00\x00' + bytes(7)), (clock_of_cdr, b'\x00\x01'),
    (transform_header_of_cdr, b'\x00\x01\x00\x00\x01\x00\x00\x00' + CUT[4:]),
    (transform_header_of_cdr, b'\x00\x01\x00\x00\x01\x00')])
def test_headers_that_are_not_cdr_or_cut_short_are_refused(read, data):
    with pytest.raises(ValueError):
        read(data)


def test_control_messages_are_packed_layouts_and_misfits_are_named():
    """A stamped layout packs the stamp and the numbers; encode_stamped gives the same bytes."""
    permit = stamped_layout(STEP_PERMIT_FIELDS, 'coordinator')
    assert list(permit.scalar_offsets) == ['header.stamp.sec', 'header.stamp.nanosec', 'epoch',
                                           'step', 'step_size', 'command']
    packed = permit.pack((5, 6, 1, 2 ** 33, 1e-3, 2))
    assert packed == encode_stamped(STEP_PERMIT_FIELDS, 'coordinator', 5, 6, (1, 2 ** 33, 1e-3, 2))
    got = decode_stamped(STEP_PERMIT_FIELDS, packed)
    assert (got.sec, got.nanosec, got.epoch, got.step, got.step_size, got.command) == \
        (5, 6, 1, 2 ** 33, 1e-3, 2)
    with pytest.raises(ValueError, match=r'field epoch: -1 does not fit'):
        permit.pack((5, 6, -1, 0, 0.0, 0))
    with pytest.raises(ValueError, match='5 numbers for the 6'):
        permit.pack((5, 6, 1, 2, 0.0))
    with pytest.raises(ValueError, match='field message: expected a string'):
        encode_stamped(STEP_ACK_FIELDS, 'muscles', 0, 0, (0, 0, 1, 7))
    assert clock_layout().pack((-1, 5)) == encode_message(
        {'clock.sec': -1, 'clock.nanosec': 5}, CLOCK_FIELDS)


def test_messages_of_one_layout_encode_their_own_numbers():
    """encode_message fills one layout per constant parts: nothing of a message stays."""
    spec = MESSAGE_FIELDS['sensor_msgs/msg/JointState']
    first = {'header.stamp.sec': 1, 'name': ('a', 'b'), 'position': [1.0, 2.0],
             'velocity': [3.0, 4.0], 'effort': [5.0, 6.0]}
    second = {'name': ('a', 'b'), 'position': [-1.0, -2.0]}
    data_first, data_second = encode_message(first, spec), encode_message(second, spec)
    assert decode_message(data_first, spec)['velocity'].tolist() == [3.0, 4.0]
    decoded = decode_message(data_second, spec)
    assert decoded['header.stamp.sec'] == 0 and decoded['velocity'].size == 0
    assert decoded['position'].tolist() == [-1.0, -2.0]
    with pytest.raises(ValueError, match=r'field header.stamp.sec: 2147483648 does not fit'):
        encode_message({**first, 'header.stamp.sec': 2 ** 31}, spec)
    assert decode_message(encode_message(first, spec), spec)['header.stamp.sec'] == 1
