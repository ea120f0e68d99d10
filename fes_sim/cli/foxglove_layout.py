"""A Foxglove layout of a scenario's run: the body in 3D, its free joints, its stimulated muscles.

``python -m fes_sim.cli.foxglove_layout SCENARIO.yaml -o LAYOUT.json`` writes
the layout that ``config/foxglove/`` ships for the seed scenarios, built
with foxglove-sdk's layout classes (``foxglove.layouts``), for a run served
by ``fes-sim run --live`` or ``fes-sim play --live`` or for its recording
opened in Foxglove:

- a 3D panel: Human 36 from ``/robot_description`` posed by ``/tf``, the
  camera on ``pelvis``;
- a plot of every free joint's angle (``/joint_states.position[i]``, rad;
  ``i`` its place in the body's joint order);
- a plot of every stimulated muscle's force (``/fes/muscle_states.force[i]``,
  N; ``i`` its place in the scenario's muscle order);
- with voluntary drives, a plot of those muscles' activation from EMG
  (``/fes/muscle_states.activation[i]``, 1);
- the stimulation: the latest ``/fes/stimulation`` message (channels, pulse
  widths, intensities, frequencies) and the run's state over time;
- a ride's (docs/cycling.md) also its cadence (rpm) and the muscles' power
  (W) from ``/fes/cycling``; the 3D panel shows the crank and pedals (``/tf``).

The indices are the scenario's: a layout fits the runs of its scenario.
"""

import argparse
from pathlib import Path
import sys
from typing import Any, Optional, Sequence

from fes_sim.body.urdf import JOINT_NAMES
from fes_sim.scenario import load, Scenario

DISPLAY_FRAME = 'pelvis'        # the body's root link (the URDF's)


def stimulated_muscles(scenario: Scenario) -> list[str]:
    """Return the muscles some stimulation setting of ``scenario`` drives, in muscle order.

    Without an internal protocol (an external controller drives the
    channels): every muscle.
    """
    channels = {setting.channel for setting in scenario.stimulation}
    driven = [m for m in scenario.muscle_names if m in channels]
    return driven or list(scenario.muscle_names)


def build_layout(scenario: Scenario) -> Any:
    """Return the ``foxglove.layouts.Layout`` of ``scenario`` (module docstring)."""
    import foxglove.layouts as fl
    joints = [JOINT_NAMES.index(j) for j in scenario.body.free_joints]
    muscles = [scenario.muscle_names.index(m) for m in stimulated_muscles(scenario)]
    body = fl.ThreeDeePanel(title='Human 36', config=fl.ThreeDeeConfig(
        follow_tf=DISPLAY_FRAME, follow_mode='follow-position',
        topics={'/robot_description': fl.BaseRendererUrdfTopicSettings(visible=True)}))
    angles = fl.PlotPanel(title='free joints: angle (rad)', config=fl.PlotConfig(
        paths=[fl.PlotSeries(value=f'/joint_states.position[{i}]', label=JOINT_NAMES[i],
                             timestamp_method='receiveTime') for i in joints],
        show_legend=True, y_axis_label='rad'))
    forces = fl.PlotPanel(title='stimulated muscles: force (N)', config=fl.PlotConfig(
        paths=[fl.PlotSeries(value=f'/fes/muscle_states.force[{i}]',
                             label=scenario.muscle_names[i], timestamp_method='receiveTime')
               for i in muscles],
        show_legend=True, y_axis_label='N'))
    plots = [angles, forces]
    driven = [i for i, d in enumerate(scenario.voluntary) if d is not None]
    if driven:
        plots.append(fl.PlotPanel(title='voluntary muscles: activation (1)',
                                  config=fl.PlotConfig(paths=[
                                      fl.PlotSeries(value=f'/fes/muscle_states.activation[{i}]',
                                                    label=scenario.muscle_names[i],
                                                    timestamp_method='receiveTime')
                                      for i in driven], show_legend=True, y_axis_label='1')))
    stimulation = fl.RawMessagesPanel(title='stimulation', config=fl.RawMessagesConfig(
        topic_path='/fes/stimulation', expansion='all'))
    run_state = fl.StateTransitionsPanel(title='run state', config=fl.StateTransitionsConfig(
        paths=[fl.StateTransitionsSeries(value='/fes/run_state.state', label='state',
                                         timestamp_method='receiveTime')]))
    ride = [fl.SplitItem(proportion=1.0, content=fl.PlotPanel(
        title='ride: cadence (rpm), power (W)', config=fl.PlotConfig(
            paths=[fl.PlotSeries(value=f'/fes/cycling.{field}', label=label,
                                 timestamp_method='receiveTime')
                   for field, label in (('cadence', 'cadence (rpm)'),
                                        ('power', "muscles' power (W)"))],
            show_legend=True)))] if scenario.cycling is not None else []
    right = fl.SplitContainer(direction='column', items=ride + [
        *(fl.SplitItem(proportion=1.0, content=plot) for plot in plots),
        fl.SplitItem(proportion=1.0, content=fl.SplitContainer(direction='row', items=[
            fl.SplitItem(proportion=1.0, content=stimulation),
            fl.SplitItem(proportion=1.0, content=run_state)]))])
    return fl.Layout(content=fl.SplitContainer(direction='row', items=[
        fl.SplitItem(proportion=1.0, content=body), fl.SplitItem(proportion=1.2, content=right)]))


def layout_json(scenario: Scenario) -> str:
    """Return the layout of ``scenario`` as the JSON text Foxglove imports (indented)."""
    import json
    return json.dumps(json.loads(build_layout(scenario).to_json()), indent=2) + '\n'


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Write the layout of a scenario file; exit code 0, or 2 for a bad scenario."""
    parser = argparse.ArgumentParser(prog='python -m fes_sim.cli.foxglove_layout',
                                     description='Write a Foxglove layout for the runs of a '
                                     'scenario (3D body, joint angles, muscle forces, '
                                     'stimulation).')
    parser.add_argument('scenario', type=Path, help='scenario YAML file')
    parser.add_argument('--output', '-o', type=Path, required=True, metavar='LAYOUT.json')
    args = parser.parse_args(argv)
    try:
        text = layout_json(load(args.scenario))
    except ValueError as err:
        print(f'{parser.prog}: error: {err}', file=sys.stderr)
        return 2
    args.output.write_text(text, encoding='utf-8')
    return 0


if __name__ == '__main__':
    sys.exit(main())
