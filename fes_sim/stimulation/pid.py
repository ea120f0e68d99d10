"""Closed-loop stimulation: a PID on one joint angle that sets the pulse width of two channels.

The example external controller (:mod:`fes_sim.ros.nodes.controller`) is this
module behind a ROS node. The error e = target - angle (rad) drives
u = kp e + ki integral(e) + kd de/dt (s of pulse width); u > 0 stimulates the
``flexor`` channel with pulse width u, u < 0 the ``extensor`` with -u, both
clamped to [0, pw_max], at a fixed intensity and frequency. The integral
stops growing while the output is saturated (anti-windup by clamping).
"""

from dataclasses import dataclass
import math

_NS_PER_S = 1_000_000_000


@dataclass(frozen=True)
class PidGains:
    """Gains on a joint angle error (rad) giving a pulse width (s)."""

    # Tuned by hand on config/external_control.yaml in lockstep at 1 kHz (right
    # knee to 0.3 rad from standing): within 0.01 rad after 2 s, overshoot 0.01
    # rad, rms error 6 mrad over 2-4 s.
    kp: float = 1e-3      # s/rad
    ki: float = 2e-3      # s/(rad s)
    kd: float = 6e-4      # s/(rad/s)


@dataclass(frozen=True)
class PidStimulationConfig:
    """What the controller drives and with which fixed pulse parameters."""

    joint: str = 'right_knee'
    target_rad: float = 0.3
    flexor: str = 'right_hamstrings'
    extensor: str = 'right_quadriceps'
    pw_max_s: float = 450e-6       # s, below MuscleParams.pw_max_s
    intensity_a: float = 0.08      # A
    frequency_hz: float = 40.0     # Hz [chosen: fused tetanus, surface FES range 20-50 Hz]
    gains: PidGains = PidGains()


class PidStimulation:
    """The controller state: integral and previous error."""

    def __init__(self, config: PidStimulationConfig) -> None:
        for name in ('pw_max_s', 'intensity_a', 'frequency_hz'):
            value = getattr(config, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f'controller: {name} must be a finite number >= 0, got {value!r}')
        if config.flexor == config.extensor:
            raise ValueError('controller: flexor and extensor must be different channels')
        self.config = config
        self.reset()

    def reset(self) -> None:
        self._integral = 0.0
        self._previous: 'float | None' = None
        self.output = 0.0

    def command(self, angle_rad: float, dt: float, target_rad: 'float | None' = None
                ) -> tuple[tuple[str, str], tuple[float, float], tuple[float, float],
                           tuple[float, float]]:
        """One control update from the measured angle; dt (s) since the previous one.

        target_rad: the target now (rad), for a moving target; None: the
        configured ``target_rad``. Returns (channels, pulse widths s, intensities
        A, frequencies Hz) for a fes_sim_msgs/Stimulation message naming both channels.
        """
        cfg = self.config
        gains = cfg.gains
        error = (cfg.target_rad if target_rad is None else target_rad) - angle_rad
        derivative = 0.0 if self._previous is None or dt <= 0.0 else \
            (error - self._previous) / dt
        self._previous = error
        integral = self._integral + error * max(dt, 0.0)
        u = gains.kp * error + gains.ki * integral + gains.kd * derivative
        if abs(u) < cfg.pw_max_s or (u > 0.0) != (error > 0.0):
            self._integral = integral     # anti-windup: integrate only when not pushing a limit
        u = min(max(u, -cfg.pw_max_s), cfg.pw_max_s)
        self.output = u
        flexor_pw, extensor_pw = max(u, 0.0), max(-u, 0.0)
        on = (cfg.frequency_hz if flexor_pw > 0.0 else 0.0,
              cfg.frequency_hz if extensor_pw > 0.0 else 0.0)
        return ((cfg.flexor, cfg.extensor), (flexor_pw, extensor_pw),
                (cfg.intensity_a, cfg.intensity_a), on)


class StampedPid:
    """The PID on a stream of stamped joint angles, as a controller node runs it.

    One command per new stamp, dt from the previous stamp; a stamp earlier
    than the previous one means the simulation went back (a reset): the PID
    starts over. stop_after_s (s, simulated; 0 = never): from that stamp on
    no command is computed (:meth:`command` returns None).
    """

    def __init__(self, pid: PidStimulation, stop_after_s: float = 0.0) -> None:
        if not (math.isfinite(stop_after_s) and stop_after_s >= 0.0):
            raise ValueError(f'controller: stop_after must be a finite number >= 0, '
                             f'got {stop_after_s!r}')
        self.pid = pid
        self.stop_after_s = stop_after_s
        self.last_ns: 'int | None' = None    # stamp of the latest command (ns)

    def reset(self) -> None:
        """Start over: no previous stamp, the PID's state cleared."""
        self.pid.reset()
        self.last_ns = None

    def is_repeat(self, stamp_ns: int) -> bool:
        """Whether ``stamp_ns`` is the stamp of the latest command."""
        return self.last_ns is not None and stamp_ns == self.last_ns

    def command(self, stamp_ns: int, angle_rad: float) -> 'tuple | None':
        """Return the command for the angle stamped ``stamp_ns`` (ns), as PidStimulation's.

        None once the stamp has passed ``stop_after_s``.
        """
        if self.last_ns is not None and stamp_ns < self.last_ns:
            self.reset()
        dt = 0.0 if self.last_ns is None else (stamp_ns - self.last_ns) / _NS_PER_S
        self.last_ns = stamp_ns
        if self.stop_after_s > 0.0 and stamp_ns / _NS_PER_S >= self.stop_after_s:
            return None
        return self.pid.command(angle_rad, dt)
