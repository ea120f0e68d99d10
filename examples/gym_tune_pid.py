"""Tune the PID baseline's gains on a Gymnasium task, the episodes spread over a Dask cluster.

The two pieces together: the Gymnasium environment (fes_sim.gym) scores a set of
gains by the return of seeded episodes (fes_sim.gym.evaluate_policy), and the
sweep's cluster (fes_sim.sweep.connect: an embedded LocalCluster on 127.0.0.1,
or a running cluster with --scheduler) runs one evaluation per task. The search
is the cross-entropy method on log10 of (kp, ki, kd): each round draws
--candidates gains from a normal distribution, evaluates them in parallel, and
moves the distribution to the best quarter; it starts at the shipped gains
(fes_sim.gym.policy.TASK_GAINS). Every evaluation is a row of a Parquet table
(round, kp, ki, kd, mean_return, rms_error_rad, seconds), as a sweep writes one:

    .venv/bin/python examples/gym_tune_pid.py [--rounds 3] [--candidates 8]
        [--episodes 2] [-o out/pid_tuning.parquet] [--scheduler tcp://127.0.0.1:8786]

The episodes are seeded (seed + i), so a set of gains always gets the same
score, and the tuned gains can be checked with examples/gym_pid_baseline.py
(whose seeds are the same) or run against the co-simulation by the controller
node (policy:=fes_sim.gym.policy:PidPolicy with the gains as its parameters,
docs/gym.md).
"""

import argparse
from pathlib import Path
import time

import numpy as np
import pandas as pd

from fes_sim.files import write_atomically
from fes_sim.gym.policy import TASK_GAINS
from fes_sim.sweep import connect

PID = 'fes_sim.gym.policy:PidPolicy'
GAINS = ('kp', 'ki', 'kd')


def score(env_id: str, gains: dict, seed: int, episodes: int) -> dict:
    """Evaluate one set of gains (a task on a worker): the mean return and rms error."""
    from fes_sim.gym import evaluate_policy
    start = time.perf_counter()
    result = evaluate_policy(env_id, PID, seed=seed, episodes=episodes, policy_kwargs=gains)
    return {**gains, 'mean_return': result.mean_return, 'rms_error_rad': result.rms_error_rad,
            'seconds': time.perf_counter() - start}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--env', default='fes_sim/KneeTracking-v0')
    parser.add_argument('--rounds', type=int, default=3)
    parser.add_argument('--candidates', type=int, default=8, help='gains per round')
    parser.add_argument('--episodes', type=int, default=2, help='seeded episodes per score')
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--scheduler', default=None, help='tcp://HOST:PORT of a running cluster')
    parser.add_argument('--workers', type=int, default=None)
    parser.add_argument('-o', '--output', default='out/pid_tuning.parquet')
    args = parser.parse_args()
    if args.rounds < 1 or args.candidates < 4 or args.episodes < 1:
        parser.error('--rounds >= 1, --candidates >= 4 and --episodes >= 1')
    output = Path(args.output)
    output.parent.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(args.seed)
    import gymnasium
    action = gymnasium.make(args.env).unwrapped.task.action
    start = TASK_GAINS[action]
    mean = np.log10([start.kp, start.ki, start.kd])
    spread = np.full(3, 0.5)                  # decades
    rows = []
    with connect(args.scheduler, args.workers) as client:
        baseline = client.submit(score, args.env, dict(zip(GAINS, 10.0 ** mean)), args.seed,
                                 args.episodes, pure=False).result()
        rows.append({'round': 0, **baseline})
        print(f'{args.env}: shipped gains kp {start.kp:.3g}, ki {start.ki:.3g}, '
              f'kd {start.kd:.3g}: mean return {baseline["mean_return"]:.1f}, rms error '
              f'{baseline["rms_error_rad"]:.4f} rad')
        for r in range(1, args.rounds + 1):
            draws = 10.0 ** rng.normal(mean, spread, size=(args.candidates, 3))
            futures = client.map(score, [args.env] * len(draws),
                                 [dict(zip(GAINS, map(float, d))) for d in draws],
                                 [args.seed] * len(draws), [args.episodes] * len(draws),
                                 pure=False)
            found = client.gather(futures)
            rows += [{'round': r, **f} for f in found]
            elite = sorted(found, key=lambda f: -f['mean_return'])[:max(2, len(found) // 4)]
            logs = np.log10([[e[g] for g in GAINS] for e in elite])
            mean, spread = logs.mean(axis=0), np.maximum(logs.std(axis=0), 0.05)
            best = elite[0]
            print(f'round {r}: best kp {best["kp"]:.3g}, ki {best["ki"]:.3g}, kd '
                  f'{best["kd"]:.3g}: mean return {best["mean_return"]:.1f}, rms error '
                  f'{best["rms_error_rad"]:.4f} rad')
    table = pd.DataFrame(rows)
    write_atomically(output, lambda tmp: table.to_parquet(tmp, index=False))
    best = table.loc[table['mean_return'].idxmax()]
    print(f'best of {len(table)} evaluations: kp {best.kp:.3g}, ki {best.ki:.3g}, '
          f'kd {best.kd:.3g}, mean return {best.mean_return:.1f} (shipped '
          f'{baseline["mean_return"]:.1f}); table: {output}')


if __name__ == '__main__':
    main()
