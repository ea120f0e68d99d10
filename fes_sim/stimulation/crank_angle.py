"""Stimulation by crank angle: each channel on inside its window of the crank's turn.

A ``crank_angle`` protocol block gives each channel a window [start, end]
of the crank angle (deg, the convention of :mod:`fes_sim.body.cycling.config`:
0 with the right crank at the right hip, positive forward; a window may
wrap through 0), ramps at its edges, and the stimulation inside it::

    - type: crank_angle
      pattern: ema            # default windows (EMA_PATTERN), or none
      pulse_width: 5.0e-4     # s
      intensity: 0.05         # A, at the window's plateau
      frequency: 30.0         # Hz
      ramp_deg: 10.0          # deg, each edge
      advance_deg: 35.0       # phase advance at advance_at_deg_s ...
      advance_at_deg_s: 300.0 # ... growing with the crank speed
      windows:                # per channel: [start_deg, end_deg] or a mapping with
        right_vasti: [40, 140]  # start_deg, end_deg and its own pulse_width,
                                # intensity, frequency, ramp_deg

At crank angle theta and speed omega the window is read at theta +
advance_deg (omega / advance_at_deg_s) (the EMA team's rule, lara-unb/
ema_fes_cycling ``scripts/ema/modules/control.py``: the window moves earlier
by (speed / 300 deg/s) x 35 deg, ahead of the muscles' electromechanical
delay). Inside the window the intensity is the channel's times the factor
min(1, a / ramp, (w - a) / ramp), a the angle into the window, w its width
(the EMA team's ramp: linear over ramp_deg at each edge, scaling the
current); outside it the channel is off. The pulse width and frequency stay
the channel's.

EMA_PATTERN is the EMA team's published pattern (``config/control.yaml``:
quadriceps left 280-20 deg, right 100-200; hamstrings left 30-105, right
210-285; gluteus left 70-170, right 250-350; 10 deg ramps; phase advance 35
deg at 300 deg/s) in our convention. Their angle's zero is not documented;
we derive it from the quadriceps, which push the pedal away from the hip:
in our convention the right leg pushes for theta in (0, 180) deg, centred on
90, and their right quadriceps' window is centred on 150, the left's on 330
(our 270), so theta = theirs - EMA_ZERO_OFFSET_DEG (60 deg). Their
quadriceps channel drives the vasti and the rectus femoris here.
"""

from dataclasses import dataclass
import math
from typing import Any, Mapping, Sequence

from numba import njit
import numpy as np

from fes_sim.keys import refuse_unknown

_DEG = math.pi / 180.0

# The EMA team's angle minus ours (deg): module docstring.
EMA_ZERO_OFFSET_DEG = 60.0
# Their windows in their angle (deg) [lara-unb/ema_fes_cycling config/control.yaml].
EMA_WINDOWS_THEIRS_DEG: Mapping[str, tuple[float, float]] = {
    'left_quadriceps': (280.0, 20.0), 'right_quadriceps': (100.0, 200.0),
    'left_hamstrings': (30.0, 105.0), 'right_hamstrings': (210.0, 285.0),
    'left_gluteus': (70.0, 170.0), 'right_gluteus': (250.0, 350.0),
}
# Their muscle groups as this package's lower-limb muscles (config/lower_limb.yaml).
EMA_GROUP_MUSCLES: Mapping[str, tuple[str, ...]] = {
    'quadriceps': ('vasti', 'rectus_femoris'), 'hamstrings': ('hamstrings',),
    'gluteus': ('gluteus_maximus',),
}
EMA_RAMP_DEG = 10.0             # [control.py: ramp_degrees]
EMA_ADVANCE_DEG = 35.0          # [control.yaml: Shift]
EMA_ADVANCE_AT_DEG_S = 300.0    # [control_node.py: speed_ref]
# Their stimulation: pulse width 500 us, current up to 110 mA
# [lara-unb/ema_fes_cycling, its stimulator settings].
EMA_PULSE_WIDTH_S = 5e-4


def _wrap_deg(angle: float) -> float:
    return angle % 360.0


def ema_pattern() -> dict[str, tuple[float, float]]:
    """Return the EMA team's windows by muscle name, our convention (deg, in [0, 360))."""
    out = {}
    for group_side, (start, end) in EMA_WINDOWS_THEIRS_DEG.items():
        side, group = group_side.split('_', 1)
        for muscle in EMA_GROUP_MUSCLES[group]:
            out[f'{side}_{muscle}'] = (_wrap_deg(start - EMA_ZERO_OFFSET_DEG),
                                       _wrap_deg(end - EMA_ZERO_OFFSET_DEG))
    return out


EMA_PATTERN = ema_pattern()
BLOCK_KEYS = {'type', 'pattern', 'pulse_width', 'intensity', 'frequency', 'ramp_deg',
              'advance_deg', 'advance_at_deg_s', 'windows'}
WINDOW_KEYS = {'start_deg', 'end_deg', 'pulse_width', 'intensity', 'frequency', 'ramp_deg'}
PATTERNS = ('ema', 'none')


@dataclass(frozen=True)
class CrankWindow:
    """One channel's window: start and width (rad), ramp (rad), its stimulation (s, A, Hz)."""

    channel: str
    start_rad: float
    width_rad: float
    ramp_rad: float
    pulse_width: float
    intensity: float
    frequency: float


@dataclass(frozen=True)
class CrankPattern:
    """Every channel's window and the phase advance (s): theta_read = theta + lead_s * omega.

    lead_s = advance_deg / advance_at_deg_s (the advance per unit crank speed).
    """

    windows: tuple[CrankWindow, ...] = ()
    lead_s: float = EMA_ADVANCE_DEG / EMA_ADVANCE_AT_DEG_S

    @property
    def channels(self) -> tuple[str, ...]:
        return tuple(w.channel for w in self.windows)

    def arrays(self, names: Sequence[str]) -> tuple[np.ndarray, ...]:
        """Return the windows as the compiled :func:`pattern_into` takes them.

        (rows in ``names``, start, width, ramp (rad), pulse width s,
        intensity A, frequency Hz).
        """
        names = list(names)
        rows = np.array([names.index(w.channel) for w in self.windows], dtype=np.int64)
        table = np.array([[w.start_rad, w.width_rad, w.ramp_rad, w.pulse_width, w.intensity,
                           w.frequency] for w in self.windows]).reshape(-1, 6)
        return (rows,) + tuple(table[:, j].copy() for j in range(6))

    def factor(self, channel: str, theta: float, omega: float) -> float:
        """Return the intensity multiplier (0-1) of ``channel`` at theta (rad), omega (rad/s)."""
        for w in self.windows:
            if w.channel == channel:
                return window_factor(theta + self.lead_s * omega, w.start_rad, w.width_rad,
                                     w.ramp_rad)
        raise ValueError(f'crank pattern: no window for channel {channel!r}')


@njit(cache=True, nogil=True, inline='always')
def window_factor(theta, start, width, ramp):
    """min(1, a / ramp, (width - a) / ramp) inside [start, start + width] (mod 2 pi), else 0."""
    a = (theta - start) % (2.0 * math.pi)
    if a > width:
        return 0.0
    if ramp <= 0.0:
        return 1.0
    return min(1.0, a / ramp, (width - a) / ramp)


@njit(cache=True, nogil=True)
def pattern_into(theta, omega, lead, rows, start, width, ramp, pw_on, amp_on, freq_on, pw, amp,
                 freq):
    """Write the pattern's settings at (theta rad, omega rad/s) into the muscles' pw, amp, freq."""
    read = theta + lead * omega
    for i in range(rows.shape[0]):
        f = window_factor(read, start[i], width[i], ramp[i])
        row = rows[i]
        if f > 0.0:
            pw[row] = pw_on[i]
            amp[row] = amp_on[i] * f
            freq[row] = freq_on[i]
        else:
            pw[row] = 0.0
            amp[row] = 0.0
            freq[row] = 0.0


def _number(block: Mapping[str, Any], key: str, where: str, default: 'float | None' = None,
            positive: bool = False) -> float:
    if key not in block:
        if default is None:
            raise ValueError(f'{where}: missing key {key!r}')
        return float(default)
    value = block[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or \
            not math.isfinite(value) or value < 0.0 or (positive and value == 0.0):
        raise ValueError(f'{where}.{key}: must be a finite number {"> 0" if positive else ">= 0"}'
                         f', got {value!r}')
    return float(value)


def _angle(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or \
            not math.isfinite(value):
        raise ValueError(f'{where}: must be a finite angle (deg), got {value!r}')
    return float(value)


def pattern_from_blocks(blocks: Sequence[tuple[int, Mapping[str, Any]]], where: str,
                        muscles: Sequence[str]) -> CrankPattern:
    """Validate the ``crank_angle`` blocks of a scenario's stimulation list ``where``.

    ``blocks``: (position in the list, block) pairs, in order; ``muscles`` the
    scenario's muscles (a window's channel must be one; the EMA pattern
    takes those it names that the scenario has). ValueError names the bad key.
    """
    windows: list[CrankWindow] = []
    lead = None
    for n, block in blocks:
        here = f'{where}[{n}]'
        refuse_unknown(here, block, BLOCK_KEYS, ' for a crank_angle block')
        pattern = block.get('pattern', 'ema')
        if pattern not in PATTERNS:
            raise ValueError(f'{here}.pattern: must be one of {list(PATTERNS)}, '
                             f'got {pattern!r}')
        pw = _number(block, 'pulse_width', here, EMA_PULSE_WIDTH_S)
        amp = _number(block, 'intensity', here)
        freq = _number(block, 'frequency', here, positive=True)
        ramp = _number(block, 'ramp_deg', here, EMA_RAMP_DEG)
        advance = _number(block, 'advance_deg', here, EMA_ADVANCE_DEG)
        at = _number(block, 'advance_at_deg_s', here, EMA_ADVANCE_AT_DEG_S, positive=True)
        block_lead = advance / at
        if lead is not None and abs(lead - block_lead) > 1e-15:
            raise ValueError(f'{here}.advance_deg: every crank_angle block must have the same '
                             f'phase advance (advance_deg / advance_at_deg_s)')
        lead = block_lead
        spec: dict[str, Any] = ({m: list(w) for m, w in EMA_PATTERN.items() if m in muscles}
                                if pattern == 'ema' else {})
        given = block.get('windows', {})
        if not isinstance(given, Mapping):
            raise ValueError(f'{here}.windows: must map channels to [start_deg, end_deg], '
                             f'got {given!r}')
        spec.update(given)
        if not spec:
            raise ValueError(f'{here}: no window (pattern {pattern!r} names none of the '
                             f"scenario's muscles and windows is empty)")
        for channel, window in spec.items():
            w_where = f'{here}.windows.{channel}'
            if channel not in muscles:
                raise ValueError(f'{w_where}: not a scenario muscle; muscles: {list(muscles)}')
            if isinstance(window, (list, tuple)):
                if len(window) != 2:
                    raise ValueError(f'{w_where}: must be [start_deg, end_deg], got {window!r}')
                window = {'start_deg': window[0], 'end_deg': window[1]}
            if not isinstance(window, Mapping):
                raise ValueError(f'{w_where}: must be [start_deg, end_deg] or a mapping, '
                                 f'got {window!r}')
            refuse_unknown(w_where, window, WINDOW_KEYS)
            for key in ('start_deg', 'end_deg'):
                if key not in window:
                    raise ValueError(f'{w_where}: missing key {key!r}')
            start = _angle(window['start_deg'], f'{w_where}.start_deg')
            end = _angle(window['end_deg'], f'{w_where}.end_deg')
            width = (end - start) % 360.0
            if width == 0.0:
                raise ValueError(f'{w_where}: the window is empty (start_deg = end_deg)')
            w_ramp = _number(window, 'ramp_deg', w_where, ramp)
            if any(w.channel == channel for w in windows):
                raise ValueError(f'{w_where}: the channel has a window already')
            windows.append(CrankWindow(
                channel, _wrap_deg(start) * _DEG, width * _DEG, w_ramp * _DEG,
                _number(window, 'pulse_width', w_where, pw),
                _number(window, 'intensity', w_where, amp),
                _number(window, 'frequency', w_where, freq)))
    return CrankPattern(tuple(windows), EMA_ADVANCE_DEG / EMA_ADVANCE_AT_DEG_S
                        if lead is None else lead)
