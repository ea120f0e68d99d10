"""ros2msg schema text, type hashes and the offered_qos_profiles YAML (no rclpy)."""
import json
import os
from pathlib import Path
import re

from mcap_ros2._dynamic import generate_dynamic
import pytest
import yaml

from fes_sim.recording import schema
from fes_sim.recording.schema import QosProfile

PREFIXES = [Path(p) for p in os.environ['AMENT_PREFIX_PATH'].split(os.pathsep) if p]
DELIMITER = '=' * 80
FES_TYPES = ('sensor_msgs/msg/JointState', 'fes_sim_msgs/msg/MuscleStates',
             'fes_sim_msgs/msg/Stimulation', 'rosgraph_msgs/msg/Clock')


def share_file(package: str, name: str) -> Path:
    """share/PACKAGE/msg/NAME in the first ament prefix that has it (as the index looks)."""
    for prefix in PREFIXES:
        path = prefix / 'share' / package / 'msg' / name
        if path.is_file():
            return path
    raise FileNotFoundError(f'share/{package}/msg/{name} in none of {PREFIXES}')


def msg_text(package: str, name: str) -> str:
    return share_file(package, f'{name}.msg').read_text()


def test_joint_state_schema_is_rosbag2_layout():
    expected = (msg_text('sensor_msgs', 'JointState')
                + f'\n{DELIMITER}\nMSG: std_msgs/Header\n' + msg_text('std_msgs', 'Header')
                + f'\n{DELIMITER}\nMSG: builtin_interfaces/Time\n'
                + msg_text('builtin_interfaces', 'Time'))
    assert schema.ros2msg_schema('sensor_msgs/msg/JointState') == expected
    # pkg/Type names the same type.
    assert schema.ros2msg_schema('sensor_msgs/JointState') == expected


def test_dependency_order_matches_a_rosbag2_recording():
    # Delimiter lines rosbag2 (jazzy test bag rosbag2_cpp/test/rosbag2_cpp/bags/
    # only_topics.mcap) recorded for rcl_interfaces/msg/ParameterEvent: sorted
    # per file, depth first.
    text = schema.ros2msg_schema('rcl_interfaces/msg/ParameterEvent')
    assert re.findall(r'^MSG: .*$', text, re.MULTILINE) == [
        'MSG: builtin_interfaces/Time', 'MSG: rcl_interfaces/Parameter',
        'MSG: rcl_interfaces/ParameterValue']


def test_each_dependency_appears_once():
    text = schema.ros2msg_schema('nav_msgs/msg/Odometry')
    names = re.findall(r'^MSG: (.*)$', text, re.MULTILINE)
    assert len(names) == len(set(names))
    assert {'geometry_msgs/Point', 'geometry_msgs/Quaternion', 'geometry_msgs/Vector3',
            'std_msgs/Header', 'builtin_interfaces/Time'} <= set(names)
    # Every delimiter is preceded by a newline and is exactly 80 '='.
    assert text.count(f'\n{DELIMITER}\nMSG: ') == len(names)


def test_msg_dependencies_skip_primitives_comments_and_constants():
    text = ('# Header header is a comment\nuint8 MODE=1\nstring<=8 short\nHeader header\n'
            'geometry_msgs/Point[] points\nbuiltin_interfaces/Time[3] stamps\nfloat64 x 1.5\n')
    assert schema.msg_dependencies(text, 'my_msgs') == [
        'builtin_interfaces/Time', 'geometry_msgs/Point', 'my_msgs/Header']


@pytest.mark.parametrize('type_name', FES_TYPES)
def test_schema_parses_with_mcap_ros2(type_name):
    decoders = generate_dynamic(type_name, schema.ros2msg_schema(type_name))
    assert type_name in decoders or type_name.replace('/msg/', '/') in decoders


@pytest.mark.parametrize('type_name', FES_TYPES)
def test_type_hash_from_json(type_name):
    package, _, name = type_name.split('/')
    data = json.loads(share_file(package, f'{name}.json').read_text())
    expected = next(h['hash_string'] for h in data['type_hashes'] if h['type_name'] == type_name)
    value = schema.type_hash(type_name)
    assert value == expected
    assert re.fullmatch(r'RIHS01_[0-9a-f]{64}', value)


@pytest.mark.parametrize('bad', ['JointState', 'a/b/c/d', 'sensor_msgs/srv/Foo', ''])
def test_bad_type_names(bad):
    with pytest.raises(ValueError, match='message type'):
        schema.ros2msg_schema(bad)


def test_missing_definition_names_type_and_prefix(tmp_path):
    with pytest.raises(ValueError, match=r'no_such_msgs/msg/Nope.*share/no_such_msgs'):
        schema.ros2msg_schema('no_such_msgs/msg/Nope')
    with pytest.raises(ValueError, match=str(tmp_path)):
        schema.type_hash('std_msgs/msg/Header', prefixes=[tmp_path])


def test_default_qos_yaml_is_jazzy_format():
    text = schema.offered_qos_profiles_yaml(QosProfile())
    assert text == (
        '- history: keep_last\n  depth: 10\n  reliability: reliable\n  durability: volatile\n'
        '  deadline:\n    sec: 9223372036\n    nsec: 854775807\n'
        '  lifespan:\n    sec: 9223372036\n    nsec: 854775807\n'
        '  liveliness: automatic\n'
        '  liveliness_lease_duration:\n    sec: 9223372036\n    nsec: 854775807\n'
        '  avoid_ros_namespace_conventions: false')


def test_qos_yaml_round_trip():
    profiles = [QosProfile(reliability='best_effort', durability='transient_local',
                           history='keep_all', depth=0, deadline=(1, 500)), schema.CLOCK_QOS]
    loaded = yaml.safe_load(schema.offered_qos_profiles_yaml(profiles))
    assert loaded == [p.as_dict() for p in profiles]
    assert loaded[0]['deadline'] == {'sec': 1, 'nsec': 500}
    assert schema.offered_qos_profiles_yaml([]) == ''


@pytest.mark.parametrize('kwargs, field', [
    ({'reliability': 'RELIABLE'}, 'reliability'), ({'durability': 'latched'}, 'durability'),
    ({'history': 'last'}, 'history'), ({'depth': -1}, 'depth'),
    ({'deadline': (1, 2_000_000_000)}, 'deadline')])
def test_bad_qos_names_the_field(kwargs, field):
    with pytest.raises(ValueError, match=f'QosProfile.{field}'):
        QosProfile(**kwargs)


def test_dump_yaml_round_trips_awkward_values():
    value = {'empty': '', 'spaced': 'a b', 'colon': 'x: y', 'bool_like': 'true',
             'number_like': '1.5', 'none': None, 'list': [], 'map': {},
             'nested': [{'k': [1, 2], 'm': {'a': 'b'}}, 'plain', [3, []]], 'flag': False}
    loaded = yaml.safe_load(schema.dump_yaml(value))
    assert loaded == {**value, 'map': None}
