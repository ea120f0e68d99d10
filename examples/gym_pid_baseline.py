"""The PID controller as a baseline policy of the fes_sim Gymnasium tasks: its return.

For each task, the return (sum of the rewards of an episode, docs/gym.md) and
the rms tracking error of the PID policy (fes_sim.gym.policy.PidPolicy: the PID
of fes_sim/stimulation/pid.py on the knee angle), next to those of no
stimulation at all, over a few seeded episodes. Any Gymnasium agent can be
compared against these numbers on the same ids and seeds:

    .venv/bin/python examples/gym_pid_baseline.py [--episodes N] [--randomise]

--randomise draws a subject per episode (the muscles' strength and
fatigability, fes_sim.gym.subject) from the episode's seed.
"""

import argparse

import gymnasium
import numpy as np

from fes_sim.gym import ENV_IDS, evaluate_policy


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--episodes', type=int, default=3)
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--randomise', action='store_true')
    args = parser.parse_args()
    for env_id in ENV_IDS:
        if env_id == 'fes_sim/Cycling-v0':      # no joint to track: docs/gym.md, cycling
            continue
        env = gymnasium.make(env_id)      # registered when gymnasium was imported
        n = env.action_space.shape[0]
        env.close()
        print(f'{env_id}: {env.unwrapped.spaces.episode_periods} steps of '
              f'{env.unwrapped.task.control_period_s * 1e3:g} ms per episode, '
              f'{args.episodes} episodes from seed {args.seed}'
              f'{", random subjects" if args.randomise else ""}')
        for label, policy in (('PID', 'fes_sim.gym.policy:PidPolicy'),
                              ('no stimulation', lambda obs: np.zeros(n))):
            result = evaluate_policy(env_id, policy, seed=args.seed, episodes=args.episodes,
                                     randomise=args.randomise)
            returns = ', '.join(f'{r:.1f}' for r in result.returns)
            print(f'  {label:<15} mean return {result.mean_return:10.1f}  rms error '
                  f'{result.rms_error_rad:.4f} rad  (returns {returns})')


if __name__ == '__main__':
    main()
