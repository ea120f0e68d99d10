"""The figures of the command line, drawn with matplotlib (imported when one is drawn).

- :func:`figure5`: figure 5 of Eckert et al. (2009) from arrays: knee angle,
  torques, k_c, F_c, eps_c over time. Shared by ``fes-sim simulate --plot``
  (:func:`figure5_from_result`) and ``fes-sim plot`` of a recording, so a
  co-simulated recording and an in-process run look the same. A recording's
  figure has the panels of the families it holds (:func:`panels_for`): force
  and fatigue of every muscle, k_c, F_c and eps_c of the DEMAR muscles, CN,
  A, Km and tau1 of the Ding-form muscles (ding2003, ding2007, hmed2018).
- :func:`muscle_demo_figure`: the isometric quadriceps of ``fes-sim demo``
  (data: :mod:`fes_sim.muscle.demo`).
- :func:`torque_angle_figure`: the curve of ``fes-sim scan``.
"""

from pathlib import Path
import textwrap
from typing import Mapping, Sequence

import numpy as np

# Panels of figure 5, in order: (signal key, y label).
MUSCLE_PANELS = (('k_c', 'active stiffness k_c (N/m)'),
                 ('f_c', 'contractile force F_c (N)'),
                 ('eps_c', 'contractile strain eps_c (1)'))
# Every muscle, any family.
COMMON_PANELS = (('force', 'total force (N)'),
                 ('fatigue', 'fatigue: fraction of the rested maximal force left (1)'))
# Muscles with a voluntary drive (docs/emg.md).
VOLUNTARY_PANELS = (('activation', 'voluntary activation a from EMG (1)'),)
# The Ding-form families' own states (their F is the force panel).
DING_PANELS = (('c_n', 'Ding CN, normalised Ca2+-troponin complex (1)'),
               ('a', 'Ding force scaling factor A (N/s)'),
               ('km', 'Ding sensitivity of the cross-bridges Km (1)'),
               ('tau1', 'Ding force decline time constant tau1 (s)'))
# Stimulation shading, one colour per group; none of them is a curve colour
# of the angle panel (matplotlib's first two cycle colours).
SHADES = ('tab:green', 'tab:purple', 'tab:olive', 'tab:cyan', 'tab:pink', 'tab:brown')


_DEMAR_KEYS = {key for key, _ in MUSCLE_PANELS}
# The y label of each panel: symbol and unit (the title says what it is).
SHORT_LABELS = {'force': 'F (N)', 'fatigue': 'fatigue (1)', 'activation': 'a (1)',
                'k_c': 'k_c (N/m)',
                'f_c': 'F_c (N)', 'eps_c': 'eps_c (1)', 'c_n': 'CN (1)', 'a': 'A (N/s)',
                'km': 'Km (1)', 'tau1': 'tau1 (s)'}


def stimulated_groups(stimulation: Mapping[str, np.ndarray]) -> list:
    """Muscles stimulated at the same instants, grouped: ``[(names, on), ...]``.

    stimulation: muscle name -> frequency (Hz) over time; ``on`` is the
    boolean mask where the group's frequency is above 0. Muscles never
    stimulated are left out; groups come in order of first appearance.
    """
    groups: list = []
    for name, freq in stimulation.items():
        on = np.asarray(freq) > 0.0
        if not on.any():
            continue
        for names, mask in groups:
            if np.array_equal(mask, on):
                names.append(name)
                break
        else:
            groups.append(([name], on))
    return [(tuple(names), on) for names, on in groups]


def panels_for(muscles: Mapping[str, Mapping[str, np.ndarray]]) -> tuple:
    """Choose the muscle panels ((key, y label), ...) for what ``muscles`` hold.

    Force and fatigue if any muscle has them, the voluntary activation if any
    muscle has it, DEMAR's k_c, F_c, eps_c unless
    every muscle is of a Ding-form family (one that has ``c_n``), then the Ding
    panels if any muscle has ``c_n``.
    """
    have = {key for signals in muscles.values() for key in signals}
    ding = {name for name, signals in muscles.items() if 'c_n' in signals}
    panels = tuple(p for p in COMMON_PANELS + VOLUNTARY_PANELS if p[0] in have)
    if len(ding) < len(muscles) or not muscles:
        panels += MUSCLE_PANELS
    return panels + tuple(p for p in DING_PANELS if p[0] in have)


def figure5(path: 'str | Path', t_joint: np.ndarray, joints: Mapping[str, np.ndarray],
            torques: Mapping[str, np.ndarray], t_muscle: np.ndarray,
            muscles: Mapping[str, Mapping[str, np.ndarray]], title: str = '',
            stimulation: 'Mapping[str, np.ndarray] | None' = None,
            targets: 'Mapping[str, float] | None' = None,
            panels: 'Sequence[tuple[str, str]]' = MUSCLE_PANELS,
            contact: 'Mapping[str, tuple[np.ndarray, np.ndarray]] | None' = None
            ) -> Sequence[str]:
    """Draw figure 5 to ``path`` (PNG or SVG by suffix); return the panel titles.

    joints: joint name -> angle (rad) over t_joint (s); torques: joint name ->
    muscle torque (N m); muscles: muscle name -> {'k_c', 'f_c', 'eps_c', ...}
    over t_muscle (s); stimulation (optional): muscle name -> frequency (Hz)
    over t_muscle, drawn as shaded bursts behind the angle panel, one colour
    per group of muscles stimulated together; targets (optional): joint name
    -> a controller's target angle (rad), drawn as a dashed line. panels: the
    muscle panels (key, y label) after the angle and torque panels, each
    drawing the muscles that have that key (default: DEMAR's k_c, F_c, eps_c;
    :func:`panels_for` chooses by what ``muscles`` hold). contact (optional):
    foot ('right', 'left') -> (t (s), force along the foot frame's z, normal
    to the sole (N)), a panel after the torques.
    """
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    rows = 2 + bool(contact) + len(panels)
    fig, axes = plt.subplots(rows, 1, figsize=(13, 2.6 * rows), sharex=True,
                             constrained_layout=True)
    fig.suptitle(textwrap.fill(
        title or 'Knee angle, torques and contractile element states (Eckert et al. 2009, '
        'fig. 5)', 110))
    ax = axes[0]
    for name, angle in joints.items():
        line, = ax.plot(t_joint, np.degrees(angle), label=f'{name} Q')
        if targets and name in targets:
            ax.axhline(np.degrees(targets[name]), color=line.get_color(), linestyle='--',
                       linewidth=1.2, label=f'{name} target')
    if stimulation:
        for colour, (names, on) in zip(SHADES, stimulated_groups(stimulation)):
            ax.fill_between(t_muscle, 0, 1, where=on, transform=ax.get_xaxis_transform(),
                            color=colour, alpha=0.18, linewidth=0, step='post',
                            label=f'{", ".join(names)} stimulated')
    ax.set(title='knee angle Q (flexion positive)', ylabel='Q (deg)')
    ax = axes[1]
    for name, torque in torques.items():
        ax.plot(t_joint, torque, label=f'{name}')
    ax.set(title='muscle torque on the knees (flexion positive)', ylabel='torque (N m)')
    if contact:
        ax = axes[2]
        for side, (t, normal) in contact.items():
            ax.plot(t, normal, label=f'{side} foot')
        ax.set(title='floor force on each sole (foot frame z, normal to the sole)',
               ylabel='force (N)')
    for ax, (key, label) in zip(axes[2 + bool(contact):], panels):
        # One colour per muscle across the panels.
        for i, (name, signals) in enumerate(muscles.items()):
            if key not in signals or (key in _DEMAR_KEYS and 'c_n' in signals):
                continue        # not of this muscle's family
            # NaN: a sample without this muscle (each muscle node sends its own).
            values = np.asarray(signals[key])
            present = np.isfinite(values)
            ax.plot(np.asarray(t_muscle)[present], values[present], label=name,
                    color=f'C{i % 10}')
        ax.set(title=label.split(' (')[0], ylabel=SHORT_LABELS.get(key, label))
    axes[-1].set_xlabel('time (s)')
    for ax in axes:
        ax.grid(alpha=0.3)
        # Beside the panel, never over a curve.
        ax.legend(fontsize=8, loc='upper left', bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    titles = [ax.get_title() for ax in axes]
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return titles


def result_panel_signals(result) -> dict:
    """Muscle name -> {key: values} of what the figure can draw of an engine result.

    As the recording's (``fes-sim plot``): force, fatigue, k_c, F_c, eps_c of
    every muscle, the voluntary activation of each muscle with a voluntary
    drive, and each muscle's own states by their names (c_n, a, km, tau1, phi,
    ...), so that :func:`panels_for` chooses the same panels.
    """
    signals = {m: {key: result.signal(m, key) for key in ('force', 'fatigue', 'k_c', 'f_c',
                                                          'eps_c')}
               for m in result.muscle_names}
    for m, drive in zip(result.muscle_names, result.scenario.voluntary or ()):
        if drive is not None:
            signals[m]['activation'] = result.signal(m, 'activation')
    for column, (muscle, state, _) in enumerate(result.model_state_labels):
        signals[muscle].setdefault(state, result.model_states[:, column])
    return signals


def figure5_from_result(result, path: 'str | Path') -> Sequence[str]:
    """Draw :func:`figure5` of an engine Result, with the panels of ``fes-sim plot``."""
    knees = [n for n in ('right_knee', 'left_knee') if n in result.joint_names]
    signals = result_panel_signals(result)
    return figure5(
        path, result.t, {k: result.joint(k) for k in knees},
        {k: result.torque(k) for k in knees}, result.t, signals,
        title=f'{result.scenario.name}: {result.scenario.description}',
        stimulation={m: result.stimulation['frequency'][:, i]
                     for i, m in enumerate(result.muscle_names)},
        panels=panels_for(signals),
        contact={side: (result.t, w[:, 2]) for side, w in result.contact_foot.items()})


def muscle_demo_figure(path: Path) -> Path:
    """Draw the isometric muscle demo (:mod:`fes_sim.muscle.demo`) to ``path``; return it.

    Command u(t) after two pulses and the recruitment functions, then F_c of
    a twitch, 10, 25 and 50 Hz trains of each DEMAR variant, and k_c and
    eps_c of the fused trains. PNG or SVG by suffix.
    """
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    from fes_sim.muscle import demo
    from fes_sim.muscle.params import Variant

    runs = demo.isometric_runs()
    fig, axes = plt.subplots(3, 2, figsize=(12, 11), constrained_layout=True)
    fig.suptitle('DEMAR muscle model, isometric quadriceps '
                 '(Eckert et al. 2009, Table 1; command constants calibrated)')

    ax = axes[0, 0]
    tau = np.linspace(-0.005, 0.12, 2000)
    for v, style in ((Variant.ORIGINAL, '-'), (Variant.NEW, '--')):
        ax.plot(tau * 1e3, demo.command_curve(v, tau), style,
                label=f'{v.name.lower()} (fig. {2 if v == 0 else 4})')
    ax.set(title='command u(t), pulses at 0 and 50 ms', xlabel='time (ms)', ylabel='u (1/s)')
    ax.legend()

    ax = axes[0, 1]
    pw, original, new = demo.recruitment_curves()
    ax.plot(pw * 1e6, original, 'k-', label='eq. 1 (original, pw only)')
    for i, alpha in new.items():
        ax.plot(pw * 1e6, alpha, '--', label=f'eq. 6 (new), i = {i * 1e3:.0f} mA')
    ax.set(title='recruitment', xlabel='pulse width (us)', ylabel='alpha (1)')
    ax.legend(fontsize=8)

    for col, v in enumerate(Variant):
        ax = axes[1, col]
        for label, _, _ in demo.PROTOCOLS:
            run = runs[(v, label)]
            ax.plot(run['t'], run['f_c'], label=label)
        ax.set(title=f'F_c, {v.name.lower()} model', xlabel='time (s)',
               ylabel='contractile force F_c (N)')
        ax.legend(fontsize=8)

    ax = axes[2, 0]
    ax2 = axes[2, 1]
    for v, style in ((Variant.ORIGINAL, '-'), (Variant.NEW, '--')):
        for label, _, _ in demo.PROTOCOLS[2:]:
            run = runs[(v, label)]
            ax.plot(run['t'], run['k_c'], style, label=f'{v.name.lower()}, {label}')
            ax2.plot(run['t'], run['eps_c'], style, label=f'{v.name.lower()}, {label}')
    ax.set(title='active stiffness', xlabel='time (s)', ylabel='k_c (N/m)')
    ax2.set(title='contractile element strain', xlabel='time (s)', ylabel='eps_c (1)')
    ax.legend(fontsize=8)
    ax2.legend(fontsize=8)
    for a in axes.flat:
        a.grid(alpha=0.3)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def torque_angle_figure(joint: str, angles_deg: Sequence[float],
                        peak_torques_n_m: Sequence[float], title: str, path: Path) -> None:
    """Draw a scan's curve, peak muscle torque (N m) against the held angle (deg), to ``path``."""
    import matplotlib
    matplotlib.use('Agg')
    from matplotlib import pyplot as plt
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(angles_deg, peak_torques_n_m, 'o-')
    ax.axhline(0.0, color='0.6', linewidth=0.8)
    ax.set_xlabel(f'{joint} (deg)')
    ax.set_ylabel('peak muscle torque (N m)')
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def ride_figure(result, path: 'str | Path', last_s: float = 20.0) -> Path:
    """Draw a ride (:class:`fes_sim.sim.cycling.RideResult`) to ``path``; return it.

    Cadence (rpm) and the muscles' power (W, mean over each crank turn)
    against time; each muscle's crank torque (N m) against the crank angle
    (deg, our convention: docs/cycling.md) over the last ``last_s`` s, the
    figure cycling studies show; and the stimulation intensity (A) of each
    channel against the crank angle. PNG or SVG by suffix.
    """
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    t, theta = result.t, result.crank_angle
    turns = np.floor((theta - theta[0]) / (2.0 * np.pi)).astype(int)
    ends = np.flatnonzero(np.diff(turns)) + 1
    starts = np.concatenate(([1], ends[:-1]))
    turn_t = t[ends] if len(ends) else np.zeros(0)
    turn_power = np.array([np.mean(result.power_w[a:b]) for a, b in zip(starts, ends)])
    rows = result.window(last_s)
    angle = np.degrees(np.mod(theta[rows.start - 1:rows.stop - 1], 2.0 * np.pi))
    order = np.argsort(angle, kind='stable')
    fig, axes = plt.subplots(2, 2, figsize=(12, 8), constrained_layout=True)
    fig.suptitle(f'{result.scenario.name}: {result.scenario.description}')
    ax = axes[0, 0]
    ax.plot(t, result.cadence_rpm)
    ax.set(title='cadence', xlabel='time (s)', ylabel='cadence (rpm)')
    ax = axes[0, 1]
    ax.plot(turn_t, turn_power, 'o-', markersize=3)
    ax.set(title="the muscles' power, mean per crank turn", xlabel='time (s)',
           ylabel='power (W)')
    ax = axes[1, 0]
    for i, name in enumerate(result.muscle_names):
        # The torque over the step ending at row k + 1 is that at the crank of row k.
        torque = result.muscle_crank_torque[rows, i]
        ax.plot(angle[order], torque[order], label=name, linewidth=1.0)
    ax.axhline(0.0, color='0.6', linewidth=0.8)
    ax.set(title=f'crank torque per muscle, last {last_s:g} s', xlabel='crank angle (deg)',
           ylabel='crank torque (N m)', xlim=(0.0, 360.0))
    ax.legend(fontsize=7, ncol=2)
    ax = axes[1, 1]
    for i, name in enumerate(result.muscle_names):
        intensity = result.stimulation['intensity'][rows, i]
        ax.plot(angle[order], intensity[order] * 1e3, label=name, linewidth=1.0)
    ax.set(title='stimulation by crank angle', xlabel='crank angle (deg)',
           ylabel='intensity (mA)', xlim=(0.0, 360.0))
    for ax in axes.flat:
        ax.grid(True, alpha=0.3)
    out = Path(path)
    fig.savefig(out)
    plt.close(fig)
    return out
