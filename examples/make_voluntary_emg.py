"""Write config/voluntary_emg.csv: synthetic raw surface EMG of voluntary bursts, fixed seed.

Surface EMG is modelled as zero-mean Gaussian noise whose standard deviation
follows the contraction level (the amplitude-modulated noise model of surface
EMG: Hogan & Mann 1980; De Luca 1979): raw(t) = sigma_mvc * level(t) * n(t) +
baseline noise, sampled at 2 kHz, in mV. The contraction levels are
trapezoidal bursts (fractions of MVC) per muscle, listed in BURSTS. The MVC
value a scenario divides by is the envelope (fes_sim.muscle.emg.envelope) of
a simulated 3 s MVC trial of the same generator, averaged over its plateau:
printed at the end, as an experimenter would measure it.

Run from the repository root: ``python examples/make_voluntary_emg.py``.
"""

from pathlib import Path

import numpy as np

from fes_sim.muscle.emg.envelope import envelope

RATE_HZ = 2000.0          # Hz, amplifier sampling rate [chosen: common surface EMG rate]
DURATION_S = 6.0          # s, the length of config/voluntary.yaml's run
SIGMA_MVC_MV = 0.5        # mV, raw EMG standard deviation at MVC [chosen: surface EMG of
#                           the quadriceps at MVC is of the order of 1 mV peak]
BASELINE_MV = 0.005       # mV, amplifier and background noise [chosen]
SEED = 26                 # fixed: the shipped file is reproducible
# Per muscle: bursts (start s, ramp s, hold s, level as a fraction of MVC).
BURSTS = {
    'right_quadriceps': [(0.5, 0.2, 1.0, 0.3), (2.2, 0.2, 1.0, 0.6), (4.0, 0.3, 1.0, 1.0)],
    'right_hamstrings': [(2.2, 0.2, 1.0, 0.1), (4.0, 0.3, 1.0, 0.15)],   # co-contraction
    'left_quadriceps': [(0.5, 0.2, 1.0, 0.3), (2.2, 0.2, 1.0, 0.6), (4.0, 0.3, 1.0, 1.0)],
}


def level(t: np.ndarray, bursts) -> np.ndarray:
    """Return the contraction (fraction of MVC) of trapezoidal bursts at times t (s)."""
    out = np.zeros_like(t)
    for start, ramp, hold, height in bursts:
        rise = np.clip((t - start) / ramp, 0.0, 1.0)
        fall = np.clip((start + 2.0 * ramp + hold - t) / ramp, 0.0, 1.0)
        out = np.maximum(out, height * np.minimum(rise, fall))
    return out


def raw_emg(t: np.ndarray, profile: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Return raw EMG (mV): amplitude-modulated Gaussian noise plus baseline noise."""
    return (SIGMA_MVC_MV * profile * rng.standard_normal(t.size)
            + BASELINE_MV * rng.standard_normal(t.size))


def main() -> None:
    rng = np.random.default_rng(SEED)
    t = np.arange(int(round(DURATION_S * RATE_HZ))) / RATE_HZ
    columns = {name: raw_emg(t, level(t, bursts), rng) for name, bursts in BURSTS.items()}
    # The MVC trial: 3 s at full contraction; its envelope's mean over the last 2 s.
    t_mvc = np.arange(int(3.0 * RATE_HZ)) / RATE_HZ
    mvc_env, _ = envelope(raw_emg(t_mvc, np.ones_like(t_mvc), rng), RATE_HZ, mvc=1.0)
    mvc = float(np.mean(mvc_env[t_mvc >= 1.0]))
    path = Path(__file__).resolve().parents[1] / 'config' / 'voluntary_emg.csv'
    with path.open('w', encoding='utf-8') as out:
        out.write(f'# Synthetic raw surface EMG (mV), {RATE_HZ:g} Hz, seed {SEED}: '
                  f'examples/make_voluntary_emg.py. MVC envelope {mvc:.4f} mV.\n')
        out.write(','.join(['time', *columns]) + '\n')
        for k in range(t.size):
            out.write(f'{t[k]:.4f},' + ','.join(f'{columns[n][k]:.4f}' for n in columns)
                      + '\n')
    print(f'wrote {path} ({t.size} samples per muscle); MVC envelope = {mvc:.4f} mV')


if __name__ == '__main__':
    main()
