"""The model against published validation targets (sources in docs/validation.md).

``fes-sim validate`` prints the table that docs/validation.md quotes:

* pendulum (Wartenberg) test, seated, released 1.06 rad from rest as in the
  published trace: flexion peaks (0.94, 0.60, 0.38, 0.26 rad from rest) and
  the first periods (1.10, 1.10, 1.09 s);
* isometric knee torque of a fused quadriceps tetanus at full recruitment
  (20-60 N m in paraplegic subjects, unconfirmed), knee straight;
* the muscle calibration figures (docs/calibration.md).
"""

import copy
import sys

import numpy as np

from fes_sim import engine, scenario
from fes_sim.muscle.calibration import command_metrics
from fes_sim.muscle.params import muscle_params, Variant
from fes_sim.paths import config_dir

PENDULUM_RELEASE_FROM_REST_RAD = 1.06
PENDULUM_PEAKS_RAD = (0.94, 0.60, 0.38, 0.26)
PENDULUM_PERIODS_S = (1.10, 1.10, 1.09)


def pendulum_figures() -> dict[str, list[float]]:
    """Flexion peaks (rad from rest) and periods (s) of the shipped pendulum scenario."""
    data = scenario.read_yaml(config_dir() / 'pendulum.yaml')
    probe = engine.Engine(scenario.from_mapping(data))
    rest = probe.body.pendulum_parameters('right_knee')
    q_rest = float(rest.equilibrium_rad)
    data = copy.deepcopy(data)
    data['body']['joint_angles_rad'] = {'right_knee': q_rest - PENDULUM_RELEASE_FROM_REST_RAD}
    result = engine.run(scenario.from_mapping(data))
    q = result.joint('right_knee') - q_rest
    v = result.velocity[:, result.joint_names.index('right_knee')]
    turns = np.flatnonzero(np.diff(np.sign(v)) != 0) + 1
    peaks = turns[q[turns] > 0.0]
    return {'rest_rad': [q_rest], 'peaks_rad': [float(x) for x in q[peaks][:4]],
            'periods_s': [float(x) for x in np.diff(result.t[peaks])[:3]]}


def isometric_torque() -> float:
    """Peak extension torque (N m) of a 1 s fused (50 Hz) quadriceps train, knee held straight."""
    result = engine.run(scenario.load(config_dir() / 'isometric.yaml'))
    window = (result.t > 2.3) & (result.t < 3.3)
    return float(-result.torque('right_knee')[window].min())


def main(argv: 'list[str] | None' = None) -> int:
    """Print every validation figure beside its target."""
    del argv
    pend = pendulum_figures()
    print(f'pendulum test (seated, released {PENDULUM_RELEASE_FROM_REST_RAD} rad from rest at '
          f'{pend["rest_rad"][0]:.3f} rad knee flexion)')
    print('  flexion peaks (rad from rest): ' + ', '.join(f'{x:.2f}' for x in pend['peaks_rad'])
          + '  target ' + ', '.join(f'{x:.2f}' for x in PENDULUM_PEAKS_RAD))
    print('  periods (s):                   ' + ', '.join(f'{x:.3f}' for x in pend['periods_s'])
          + '  target ' + ', '.join(f'{x:.2f}' for x in PENDULUM_PERIODS_S))
    print(f'isometric knee extension torque, 50 Hz quadriceps, full recruitment: '
          f'{isometric_torque():.1f} N m  target 20-60 N m (unconfirmed)')
    for variant in Variant:
        m = command_metrics(muscle_params('quadriceps', variant))
        print(f'muscle ({variant.name.lower()}): twitch/tetanus {m["twitch_ratio"]:.3f} '
              f'(0.1-0.2), fusion {m["fusion_hz"]:.1f} Hz (20-30), rise {m["rise_s"] * 1e3:.0f} '
              'ms (80-120)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
