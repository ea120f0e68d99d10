"""DDS defaults of every fes_sim process: loopback only, unless the user chose otherwise.

DDS discovery multicasts on every network interface by default. fes_sim's
default is this host only: before a process starts
ROS, :func:`apply_localhost_defaults` sets

- ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` (rcl: discover only this host), and
- ``FASTRTPS_DEFAULT_PROFILES_FILE`` to the shipped ``config/fastdds_localhost.xml``
  (shared memory + UDPv4 on 127.0.0.1, built-in transports off),

each only if the environment does not set it already: a user's own DDS
settings, and their ``ROS_DOMAIN_ID`` (never touched), are respected, so
external nodes started in the same environment join the run.

Reaching other hosts is an explicit opt-in: ``FES_SIM_DDS=network`` leaves
the environment as it is (set your own discovery range and profile, or none
for the RMW's defaults).
"""

import os
from typing import MutableMapping, Optional

from fes_sim.files import config_dir

OPT_IN_VARIABLE = 'FES_SIM_DDS'
OPT_IN_VALUE = 'network'
LOCALHOST_PROFILE = 'fastdds_localhost.xml'


def apply_localhost_defaults(environ: Optional[MutableMapping[str, str]] = None) -> dict:
    """Set the loopback-only defaults in ``environ`` (default os.environ); return what was set.

    Call before rclpy.init(): rcl and Fast DDS read these when ROS starts.
    ValueError if FES_SIM_DDS has a value other than ``network``.
    """
    env = os.environ if environ is None else environ
    choice = env.get(OPT_IN_VARIABLE, '')
    if choice == OPT_IN_VALUE:
        return {}
    if choice:
        raise ValueError(f'{OPT_IN_VARIABLE}={choice!r}: the only value is {OPT_IN_VALUE!r} '
                         '(leave DDS settings to the environment); unset it for loopback only')
    defaults = {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
                'FASTRTPS_DEFAULT_PROFILES_FILE': str(config_dir() / LOCALHOST_PROFILE)}
    applied = {}
    for key, value in defaults.items():
        if not env.get(key):
            env[key] = value
            applied[key] = value
    return applied
