"""``fes-sim demo [-o DIR]``: the swing-up co-simulated, recorded, plotted, checked; muscles.

Writes DIR/swing_up.mcap (the recording), DIR/swing_up.png (its figure 5)
and DIR/muscle_demo.png (the isometric quadriceps). Exit codes: 0 when the
co-simulation equals the in-process engine within 1e-12 (relative), 1 when
it does not, the co-simulation's code if it failed, 2 bad input.
"""

import argparse
from pathlib import Path
import sys

DESCRIPTION = ('Run the swing-up as a ROS 2 co-simulation (every node its own process), '
               'record it, draw its figure and the isometric muscle figure, and check it '
               'against the in-process engine.')


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the options of ``fes-sim demo`` to ``parser``."""
    parser.add_argument('--output', '-o', default='out', help='output directory (default: out)')


def run(args: argparse.Namespace) -> int:
    """Run the main job: the swing-up as a ROS 2 co-simulation, recorded, plotted, checked."""
    import numpy as np

    from fes_sim import scenario
    from fes_sim.cli.figures import muscle_demo_figure
    from fes_sim.cli.info import format_info
    from fes_sim.cli.plot import plot_recording
    from fes_sim.files import check_writable, config_dir, write_atomically
    from fes_sim.recording import Recording
    from fes_sim.ros import launcher
    from fes_sim.sim import engine
    out = Path(args.output)
    if out.exists() and not out.is_dir():
        raise ValueError(f'--output {out}: is not a directory')
    check_writable(out, '--output', directory=True)
    out.mkdir(parents=True, exist_ok=True)
    path = config_dir() / 'swing_up.yaml'
    recording = out / 'swing_up.mcap'
    print(f'swing_up: co-simulation, every node its own process, recording to {recording}')
    code = launcher.run(path, output=str(recording), overwrite=True, progress=True)
    if code != 0:
        print(f'fes-sim demo: the co-simulation failed (exit code {code})', file=sys.stderr)
        return code
    with Recording.open(recording) as rec:
        print(format_info(rec))
        figure = plot_recording(rec, out / 'swing_up.png')
        joints = rec.joint_states()
        muscles = rec.muscle_states()
    print(f'wrote {out / "swing_up.png"} ({len(figure)} panels)')
    # The in-process engine is the reference the co-simulation must reproduce. A short
    # run first loads its compiled functions (numba's cache), so that the real-time
    # factor printed is the engine's, not the loading's.
    reference = scenario.load(path)
    engine.run(reference, duration_s=10 * reference.step_s)
    result = engine.run(reference)
    columns = [muscles.index(m) for m in result.muscle_names]
    pairs = ((joints.position, result.position),
             (muscles.force[:, columns], result.muscle['force']))
    difference = max(float(np.max(np.abs(got - want)) / np.max(np.abs(want)))
                     for got, want in pairs)
    print(f'in-process engine: {result.realtime_factor:.3g}x real time; largest relative '
          f'difference from the co-simulation (joint angles, muscle forces): {difference:g}')
    write_atomically(out / 'muscle_demo.png', muscle_demo_figure)
    print(f'wrote {out / "muscle_demo.png"} (twitch, unfused and fused tetanus)')
    return 0 if difference <= 1e-12 else 1
