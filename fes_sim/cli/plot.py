"""``fes-sim plot RUN.mcap [-o FIG.png|.svg|.pdf]``: the seed's figure 5 from a recording.

A ride's recording (one with a ``fes_sim_msgs/Cycling`` topic) gets the
ride's figure instead (:func:`fes_sim.cli.figures.ride_figure`: cadence and
power against time, crank torque per muscle and stimulation against crank
angle), from its Cycling and Stimulation topics (:func:`plot_ride`).

Exit codes: 0, 2 bad input (not an MCAP file, a missing topic, an unknown
figure format, an output that cannot be written, refused before the
recording is read; a cut recording, reported with a warning after its
complete chunks were used), 1 any other failure. The figure is written
under a temporary name beside its target and renamed
(:func:`fes_sim.files.write_atomically`).
"""

import argparse
from pathlib import Path
from typing import Optional, TYPE_CHECKING

from fes_sim.cli.common import PLOT_SUFFIXES, warn_if_cut
from fes_sim.files import check_writable, write_atomically

if TYPE_CHECKING:
    from fes_sim.recording.reader import MuscleStates, Recording

DESCRIPTION = ("Draw the paper's figure 5 (knee angle, knee torques, k_c, F_c, eps_c "
               'against time) from a recording.')
KNEES = ('right_knee', 'left_knee')
# The example PID controller's executable (`ros2 run fes_sim pid_controller`), as a
# recording's node list names it.
CONTROLLER_EXECUTABLE = 'pid_controller'


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the arguments of ``fes-sim plot`` to ``parser``."""
    parser.add_argument('recording', type=Path, help='the .mcap file')
    parser.add_argument('-o', '--output', type=Path,
                        help='figure file, .png, .svg or .pdf (default: RUN.png beside RUN)')
    parser.add_argument('--joint-topic', help='JointState topic (default: the only one)')
    parser.add_argument('--muscle-topic', help='MuscleStates topic (default: the only one)')


class RecordedRide:
    """A ride's recorded signals, as :func:`fes_sim.cli.figures.ride_figure` draws them.

    The attributes of :class:`fes_sim.sim.cycling.RideResult` the figure
    reads, from the recording's Cycling topic (one row per message, its
    stamps ``t``) and Stimulation topic (the intensity held over the step
    ending at each row, A); ``scenario`` has the recorded name and description.
    """

    def __init__(self, rec: 'Recording', topic: Optional[str] = None) -> None:
        from types import SimpleNamespace

        import numpy as np

        from fes_sim.recording.reader import STIMULATION
        from fes_sim.recording.writer import SCENARIO_METADATA
        ride = rec.cycling(topic)
        if len(ride) == 0:
            raise ValueError(f'{rec.path}: topic {ride.topic} has no messages')
        self.t = ride.t
        self.crank_angle = ride.crank_angle
        self.cadence_rpm = ride.cadence
        self.power_w = ride.power
        self.muscle_names = ride.names
        self.muscle_crank_torque = ride.crank_torque
        step = float(np.median(np.diff(self.t))) if len(self.t) > 1 else 0.0
        intensity = np.zeros((len(self.t), len(self.muscle_names)))
        stim_topics = [t.name for t in rec.topics.values() if t.type == STIMULATION and t.count]
        if len(stim_topics) == 1:
            stim = rec.stimulation(stim_topics[0])
            for i, name in enumerate(self.muscle_names):
                # Row k: the setting held over the step that ends at t_k.
                intensity[1:, i] = stim.held(name, self.t[:-1] + 1e-3 * step, 'intensity')
        self.stimulation = {'intensity': intensity}
        description = rec.metadata.get(SCENARIO_METADATA, {}).get('description', '')
        self.scenario = SimpleNamespace(name=rec.scenario_name or rec.path.stem,
                                        description=description)

    def window(self, last_s: Optional[float] = None) -> slice:
        """Return the rows of the last ``last_s`` seconds (as RideResult.window)."""
        import numpy as np
        if last_s is None:
            return slice(1, len(self.t))
        start = int(np.searchsorted(self.t, self.t[-1] - last_s - 1e-12))
        return slice(max(1, start), len(self.t))


def plot_ride(rec: 'Recording', path: Path, last_s: float = 20.0) -> Path:
    """Draw the ride's figure of ``rec`` to ``path`` (:class:`RecordedRide`); return it."""
    from fes_sim.cli.figures import ride_figure
    path = Path(path)
    if path.suffix.lower() not in PLOT_SUFFIXES:
        raise ValueError(f'{path}: figure format {path.suffix!r} is not one of '
                         f'{list(PLOT_SUFFIXES)}')
    ride = RecordedRide(rec)
    write_atomically(path, lambda tmp: ride_figure(ride, tmp, last_s))
    return path


def is_ride(rec: 'Recording') -> bool:
    """Whether ``rec`` is a ride's recording (it has a Cycling topic)."""
    from fes_sim.recording.reader import CYCLING
    return any(t.type == CYCLING for t in rec.topics.values())


def plot_recording(rec: 'Recording', path: Path, joint_topic: Optional[str] = None,
                   muscle_topic: Optional[str] = None) -> list:
    """Draw the seed's figure 5 of ``rec`` to ``path``; return the panel titles.

    Right (and left) knee angle Q and muscle torque (JointState position, rad,
    and effort, N m), then what the recording's families have
    (:func:`fes_sim.cli.figures.panels_for`): force (N) and fatigue (1) of every
    muscle, k_c (N/m), F_c (N) and eps_c (1) of the DEMAR muscles, CN, A, Km,
    tau1 of the Ding-form ones, against
    the header stamps (s); for a body on a floor, the force normal to each
    sole (``fes/contact/{side}_foot``); stimulated bursts shaded if a
    Stimulation topic exists,
    each setting from the log time of its message (when it reached the run,
    :meth:`fes_sim.recording.reader.Stimulation.held`).
    """
    from fes_sim.cli.figures import figure5, panels_for
    from fes_sim.recording.reader import STIMULATION
    from fes_sim.recording.writer import SCENARIO_METADATA

    path = Path(path)
    if path.suffix.lower() not in PLOT_SUFFIXES:
        raise ValueError(f'{path}: figure format {path.suffix!r} is not one of '
                         f'{list(PLOT_SUFFIXES)}')
    joints = rec.joint_states(joint_topic)
    knees = [k for k in KNEES if k in joints.names]
    if 'right_knee' not in knees:
        raise ValueError(f'{rec.path}: topic {joints.topic} has no right_knee joint; joints: '
                         f'{list(joints.names)}')
    if len(joints) == 0:
        raise ValueError(f'{rec.path}: topic {joints.topic} has no messages')
    muscles = rec.muscle_states(muscle_topic)
    if len(muscles) == 0:
        raise ValueError(f'{rec.path}: topic {muscles.topic} has no messages')
    stimulation = None
    stim_topics = [t.name for t in rec.topics.values() if t.type == STIMULATION]
    if len(stim_topics) == 1:
        stim = rec.stimulation(stim_topics[0])
        stimulation = {m: stim.held(m, muscles.t) for m in muscles.names}
    # The scenario's description when it fits on the figure's title line.
    description = rec.metadata.get(SCENARIO_METADATA, {}).get('description', '')
    name = rec.scenario_name
    title = f'{rec.path.name}: knee angle, torques and contractile element states'
    if name:
        title = f'{name} ({rec.path.name})'
        if description and len(title) + len(description) < 100:
            title = f'{title}: {description}'
    signals = muscle_panel_signals(muscles)
    return list(write_atomically(path, lambda tmp: figure5(
        tmp, joints.t, {k: joints.position[:, joints.index(k)] for k in knees},
        {k: joints.effort[:, joints.index(k)] for k in knees}, muscles.t, signals,
        title=title, stimulation=stimulation, targets=controller_targets(rec),
        panels=panels_for(signals), contact=contact_panel(rec))))


def contact_panel(rec: 'Recording') -> dict:
    """Foot -> (t (s), force along the foot frame's z (N)) of the feet's contact topics.

    Empty for a recording without them (a body without a floor).
    """
    from fes_sim.recording.reader import WRENCH_STAMPED
    out = {}
    for side in ('right', 'left'):
        for info in rec.topics.values():
            if (info.type == WRENCH_STAMPED and info.count
                    and info.name.endswith(f'fes/contact/{side}_foot')):
                wrench = rec.wrenches(info.name)
                out[side] = (wrench.t, wrench.force[:, 2])
    return out


def muscle_panel_signals(muscles: 'MuscleStates') -> dict:
    """Muscle name -> {key: (n_msgs,) values} of what the figure can draw of it.

    force, fatigue, k_c, f_c, eps_c of every muscle (fatigue only if recorded), the
    voluntary activation of each muscle whose recorded activation is ever above 0,
    and the muscle's own recorded states by their names (c_n, a, km, tau1, phi, ...).
    """
    from fes_sim.wire.fields import split_model_state_label
    keys = ('force', 'fatigue', 'k_c', 'f_c', 'eps_c') if muscles.fatigue_recorded else \
        ('force', 'k_c', 'f_c', 'eps_c')
    signals = {m: {key: muscles.signal(key)[:, i] for key in keys}
               for i, m in enumerate(muscles.names)}
    for i, m in enumerate(muscles.names):
        if (muscles.activation[:, i] > 0.0).any():
            signals[m]['activation'] = muscles.activation[:, i]
    for j, label in enumerate(muscles.state_names):
        muscle, state = split_model_state_label(label)
        if muscle in signals:
            signals[muscle].setdefault(state, muscles.state_values[:, j])
    return signals


def controller_targets(rec: 'Recording') -> dict:
    """Joint name -> target angle (rad) of each example PID controller the run started.

    Read from the node parameters the recording stores; the controller's own
    defaults (:class:`fes_sim.stimulation.pid.PidStimulationConfig`) fill in what the
    run did not set. Empty for a recording without them.
    """
    from fes_sim.recording.provenance import RUN_METADATA, nodes_from_json
    from fes_sim.stimulation.pid import PidStimulationConfig

    run_metadata = rec.metadata.get(RUN_METADATA) or {}
    try:
        nodes = nodes_from_json(run_metadata['nodes']) if 'nodes' in run_metadata else []
    except ValueError:
        return {}
    default = PidStimulationConfig()
    return {str(node.parameters.get('joint', default.joint)):
            float(node.parameters.get('target', default.target_rad))
            for node in nodes if node.executable == CONTROLLER_EXECUTABLE}


def run(args: argparse.Namespace) -> int:
    """Draw the figure of ``args.recording`` to ``args.output`` (default RUN.png)."""
    from fes_sim.recording.reader import Recording
    output = args.output or args.recording.with_suffix('.png')
    check_writable(output, '-o')
    with Recording.open(args.recording) as rec:
        if is_ride(rec):
            plot_ride(rec, output)
        else:
            plot_recording(rec, output, args.joint_topic, args.muscle_topic)
        print(f'wrote {output}', flush=True)
        return warn_if_cut('fes-sim plot', rec)
