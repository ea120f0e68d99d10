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

import contextlib
from html import escape
import os
from pathlib import Path
import tempfile
from typing import Iterable, Iterator, MutableMapping, Optional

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


# -- writer heartbeats -------------------------------------------------------

PROFILES_VARIABLE = 'FASTRTPS_DEFAULT_PROFILES_FILE'
_PROFILES_NAMESPACE = 'http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles'


def with_writer_heartbeats(profiles_xml: Optional[str], topics: Iterable[str],
                           period_s: float) -> Optional[str]:
    """Return ``profiles_xml`` plus a data_writer profile with ``period_s`` heartbeats per topic.

    rmw_fastrtps gives a publisher the data_writer profile named after its
    topic (the ROS name, ``/joint_states``); a topic the text already has a
    data_writer profile for keeps it. profiles_xml: a Fast DDS profiles
    file's text, None for none (then a file of these profiles alone).
    Returns None, to leave the environment as it is, when the text is not
    XML with a ``</profiles>`` element or nothing is to be added: a profiles
    file Fast DDS could not read would lose the transports it sets.
    """
    import xml.etree.ElementTree as ElementTree
    if profiles_xml is None:
        profiles_xml = ('<?xml version="1.0" encoding="UTF-8"?>\n'
                        f'<dds xmlns="{_PROFILES_NAMESPACE}">\n'
                        '  <profiles>\n  </profiles>\n</dds>\n')
    try:
        root = ElementTree.fromstring(profiles_xml)
    except ElementTree.ParseError:
        return None
    named = {element.get('profile_name') for element in root.iter()
             if element.tag.rsplit('}', 1)[-1] == 'data_writer'}
    wanted = [t for t in dict.fromkeys(topics) if t not in named]
    end = profiles_xml.rfind('</profiles>')
    if not wanted or end < 0:
        return None
    sec, nanosec = divmod(int(round(period_s * 1e9)), 1_000_000_000)
    added = ''.join(
        f'    <data_writer profile_name="{escape(topic, quote=True)}">\n'
        f'      <times><heartbeatPeriod><sec>{sec}</sec><nanosec>{nanosec}</nanosec>'
        '</heartbeatPeriod></times>\n    </data_writer>\n' for topic in wanted)
    line = profiles_xml.rfind('\n', 0, end) + 1
    if profiles_xml[line:end].strip():     # </profiles> not on a line of its own
        line = end
    text = profiles_xml[:line] + added + profiles_xml[line:]
    try:
        ElementTree.fromstring(text)
    except ElementTree.ParseError:
        return None
    return text


@contextlib.contextmanager
def writer_heartbeats(topics: Iterable[str], period_s: float,
                      environ: Optional[MutableMapping[str, str]] = None) -> Iterator[bool]:
    """While inside, Fast DDS profiles give the writers of ``topics`` ``period_s`` heartbeats.

    Points FASTRTPS_DEFAULT_PROFILES_FILE at a temporary copy of the current
    profiles file with the profiles of :func:`with_writer_heartbeats`, and
    restores it on leaving. Fast DDS reads that file once per process, when
    its first participant is created, and looks a publisher's profile up
    when the publisher is created: create the context and the publishers
    inside. In a process that already has a participant, or when the file
    cannot be read, nothing changes. Yields whether the profiles were set.
    """
    env = os.environ if environ is None else environ
    current = env.get(PROFILES_VARIABLE)
    text: Optional[str] = None
    try:
        text = with_writer_heartbeats(Path(current).read_text(encoding='utf-8')
                                      if current else None, topics, period_s)
    except (OSError, UnicodeDecodeError):
        text = None
    if text is None:
        yield False
        return
    handle, name = tempfile.mkstemp(prefix='fes_sim_profiles_', suffix='.xml')
    try:
        with os.fdopen(handle, 'w', encoding='utf-8') as stream:
            stream.write(text)
        env[PROFILES_VARIABLE] = name
        yield True
    finally:
        if current is None:
            env.pop(PROFILES_VARIABLE, None)
        else:
            env[PROFILES_VARIABLE] = current
        os.unlink(name)
