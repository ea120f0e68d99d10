"""fes_sim's own DDS defaults: loopback only unless the user set something or opted in."""
from pathlib import Path
import xml.etree.ElementTree as ElementTree

import pytest

from fes_sim.ros.dds import apply_localhost_defaults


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
