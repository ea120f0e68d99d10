"""fes_sim's own DDS defaults: loopback only unless the user set something or opted in."""
from pathlib import Path
import xml.etree.ElementTree as ElementTree

import pytest

from fes_sim.ros.dds import apply_localhost_defaults, with_writer_heartbeats, writer_heartbeats


def test_empty_environment_gets_loopback_only_settings():
    env: dict = {}
    applied = apply_localhost_defaults(env)
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    assert applied == env
    assert 'ROS_DOMAIN_ID' not in env
    profile = ElementTree.parse(Path(env['FASTRTPS_DEFAULT_PROFILES_FILE'])).getroot()
    text = ElementTree.tostring(profile, encoding='unicode')
    assert '127.0.0.1' in text
    builtin = [e.text for e in profile.iter() if e.tag.endswith('useBuiltinTransports')]
    assert builtin and all(value.strip() == 'false' for value in builtin)


def test_user_settings_are_kept():
    env = {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET', 'FASTRTPS_DEFAULT_PROFILES_FILE': '/x.xml',
           'ROS_DOMAIN_ID': '7'}
    assert apply_localhost_defaults(env) == {}
    assert env == {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET',
                   'FASTRTPS_DEFAULT_PROFILES_FILE': '/x.xml', 'ROS_DOMAIN_ID': '7'}


def test_network_opt_in_leaves_the_environment_alone():
    env = {'FES_SIM_DDS': 'network'}
    assert apply_localhost_defaults(env) == {}
    assert env == {'FES_SIM_DDS': 'network'}


def test_unknown_opt_in_value_is_a_clear_error():
    with pytest.raises(ValueError, match='FES_SIM_DDS'):
        apply_localhost_defaults({'FES_SIM_DDS': 'yes'})


def test_writer_heartbeats_are_added_to_the_profiles_file_and_the_file_restored(tmp_path):
    shipped = Path(apply_localhost_defaults({})['FASTRTPS_DEFAULT_PROFILES_FILE'])
    env = {'FASTRTPS_DEFAULT_PROFILES_FILE': str(shipped)}
    with writer_heartbeats(['/joint_states', '/tf', '/joint_states'], 0.01, env) as applied:
        assert applied
        temporary = Path(env['FASTRTPS_DEFAULT_PROFILES_FILE'])
        root = ElementTree.parse(temporary).getroot()
        writers = {e.get('profile_name'): e for e in root.iter() if e.tag.endswith('data_writer')}
        # The shipped profiles stay (transports, /tf's own heartbeat); one profile a topic.
        assert ElementTree.tostring(root, encoding='unicode').count('127.0.0.1') == 1
        period = writers['/joint_states'].find('.//{*}heartbeatPeriod')
        assert [period.find('{*}sec').text, period.find('{*}nanosec').text] == ['0', '10000000']
        tf = writers['/tf'].find('.//{*}heartbeatPeriod/{*}nanosec').text
        assert tf == '50000000'
        assert temporary.read_text().count('profile_name="/joint_states"') == 1
    assert env == {'FASTRTPS_DEFAULT_PROFILES_FILE': str(shipped)}
    assert not temporary.exists()


def test_writer_heartbeats_without_a_profiles_file_or_with_one_it_cannot_read(tmp_path):
    env: dict = {}
    with writer_heartbeats(['/x'], 1.5, env) as applied:
        assert applied
        root = ElementTree.parse(env['FASTRTPS_DEFAULT_PROFILES_FILE']).getroot()
        assert root.find('.//{*}data_writer').get('profile_name') == '/x'
        assert root.find('.//{*}heartbeatPeriod/{*}sec').text == '1'
    assert env == {}
    # Not XML, missing, or nothing to add: the environment is left alone.
    broken = tmp_path / 'broken.xml'
    broken.write_text('<dds><profiles>')
    for path in (broken, tmp_path / 'missing.xml'):
        env = {'FASTRTPS_DEFAULT_PROFILES_FILE': str(path)}
        with writer_heartbeats(['/x'], 0.01, env) as applied:
            assert not applied and env == {'FASTRTPS_DEFAULT_PROFILES_FILE': str(path)}
    assert with_writer_heartbeats('<dds><profiles/></dds>', ['/x'], 0.01) is None
    assert with_writer_heartbeats(None, [], 0.01) is None
