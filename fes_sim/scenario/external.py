"""The scenario's ``external`` key: who drives the stimulation besides the scenario protocol.

::

    external:
      stimulator: false      # run the internal stimulator (the scenario's protocol)? default true
      mode: free_running     # free_running (default) or lockstep
      source: controller     # lockstep: node name of the controller the muscles wait for
      timeout: 0.2           # s, simulated; free_running: a channel whose latest external
                             # command is older than this is switched off (0: never)

Any node may publish ``fes_sim_msgs/Stimulation`` on ``fes/stimulation``.
In ``lockstep`` mode the muscle nodes wait, every exchange step, for the
command of ``source`` stamped with that step (a deterministic closed loop); in
``free_running`` mode commands from any other node are held (zero-order hold)
from the muscles' next step boundary after they arrive, whatever their stamp,
and go stale ``timeout`` after the step at which they were applied.
"""

from dataclasses import dataclass
import enum
import math
from typing import Any, Mapping

from fes_sim.keys import refuse_unknown

# Stale-command timeout of free-running commands (s, simulated) [chosen: a few
# controller periods at 20-50 Hz, in the range of the communication watchdogs of
# commercial stimulators].
DEFAULT_TIMEOUT_S = 0.2
DEFAULT_SOURCE = 'controller'
INTERNAL_STIMULATOR = 'stimulator'


class ControlMode(enum.Enum):
    """How the muscle nodes take external stimulation commands."""

    FREE_RUNNING = 'free_running'   # zero-order hold of the latest command, with a timeout
    LOCKSTEP = 'lockstep'           # one command per exchange step from ``source``


@dataclass(frozen=True)
class ExternalControl:
    """Validated ``external`` section of a scenario (module docstring)."""

    stimulator: bool = True
    mode: ControlMode = ControlMode.FREE_RUNNING
    source: str = DEFAULT_SOURCE
    timeout_s: float = DEFAULT_TIMEOUT_S

    @property
    def lockstep_sources(self) -> tuple[str, ...]:
        """Node names whose Stimulation the muscle nodes wait for at every step."""
        sources = (INTERNAL_STIMULATOR,) if self.stimulator else ()
        if self.mode == ControlMode.LOCKSTEP:
            sources += (self.source,)
        return sources


_KEYS = {'stimulator', 'mode', 'source', 'timeout'}


def from_mapping(data: Any, where: str = 'scenario.external') -> ExternalControl:
    """Validate an ``external`` mapping (None: the defaults); ValueError names the bad key."""
    if data is None:
        return ExternalControl()
    if not isinstance(data, Mapping):
        raise ValueError(f'{where}: must be a mapping, got {data!r}')
    refuse_unknown(where, data, _KEYS)
    stimulator = data.get('stimulator', True)
    if not isinstance(stimulator, bool):
        raise ValueError(f'{where}.stimulator: must be true or false, got {stimulator!r}')
    mode_value = data.get('mode', ControlMode.FREE_RUNNING.value)
    try:
        mode = ControlMode(mode_value)
    except ValueError:
        raise ValueError(f'{where}.mode: must be one of '
                         f'{[m.value for m in ControlMode]}, got {mode_value!r}') from None
    source = data.get('source', DEFAULT_SOURCE)
    if not isinstance(source, str) or not source:
        raise ValueError(f'{where}.source: must be a node name, got {source!r}')
    if source == INTERNAL_STIMULATOR:
        raise ValueError(f'{where}.source: {INTERNAL_STIMULATOR!r} is the internal '
                         'stimulator; name the external controller')
    timeout = data.get('timeout', DEFAULT_TIMEOUT_S)
    if isinstance(timeout, bool) or not isinstance(timeout, (int, float)) or \
            not math.isfinite(timeout) or timeout < 0.0:
        raise ValueError(f'{where}.timeout: must be a number of seconds >= 0, got {timeout!r}')
    return ExternalControl(stimulator, mode, source, float(timeout))
