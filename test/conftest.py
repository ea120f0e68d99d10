"""Session-wide set-up for every fes_sim test: DDS traffic stays on this host.

This module runs before any test module is imported, and so before rclpy
reads its environment. It forces loopback-only DDS settings (fes_sim.ros.dds)
whatever the calling shell has, and gives the session a DDS domain of its own
so that parallel test sessions on one machine do not see each other's nodes.
"""
import os
import pathlib
import sys

import pytest

REPO_ROOT = pathlib.Path(__file__).resolve().parents[1]
LOOPBACK_PROFILE = REPO_ROOT / 'config' / 'fastdds_localhost.xml'

if 'rclpy' in sys.modules:
    raise RuntimeError('rclpy was imported before test/conftest.py could set the DDS environment')

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(LOOPBACK_PROFILE)
os.environ['RMW_IMPLEMENTATION'] = 'rmw_fastrtps_cpp'
# 100..200: clear of the interactive default (42), and low enough for Fast
# DDS's port arithmetic (domain ids above 232 overflow the UDP port range).
os.environ['ROS_DOMAIN_ID'] = str(100 + os.getpid() % 101)
# Static peers may name other hosts; the deprecated ROS_LOCALHOST_ONLY would
# override the discovery range.
os.environ.pop('ROS_STATIC_PEERS', None)
os.environ.pop('ROS_LOCALHOST_ONLY', None)
# The ament index (message definitions, package layout) is the venv prefix,
# so tests also run as plain .venv/bin/pytest without scripts/env.sh.
os.environ.setdefault('AMENT_PREFIX_PATH', sys.prefix)


def pytest_configure(config):
    # lark-parser 0.12, pinned by the ROS wheels, imports sre_parse and
    # sre_constants, deprecated since Python 3.11; not fes_sim's to fix.
    config.addinivalue_line(
        'filterwarnings',
        r'ignore:module .sre_(parse|constants). is deprecated:DeprecationWarning:lark\.utils')


@pytest.fixture(scope='session')
def validation_checks():
    """``fes_sim.cli.validation.checks()`` of the shipped model, computed once per session.

    Every figure of ``fes-sim validate`` (the rides and fatigue runs among them,
    some ten seconds): the tests that read them, or run the command on them,
    share one computation.
    """
    from fes_sim.cli import validation
    return validation.checks()
