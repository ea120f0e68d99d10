"""The figure of a fit: data and fitted model against time, and the residuals below."""

from pathlib import Path

from fes_sim.identify.fit import FitResult


def plot_fit(fit: FitResult, path: 'str | Path') -> None:
    """Write the figure of ``fit`` to ``path`` (PNG, SVG or PDF by its suffix)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(10, 6), sharex=True,
                                      gridspec_kw={'height_ratios': (3, 1)})
    top.plot(fit.t, fit.data, '.', color='0.55', markersize=2, label='data')
    top.plot(fit.t, fit.fitted, '-', color='tab:red', linewidth=1.0, label='fit')
    top.set_ylabel(f'{fit.signal} ({fit.unit})')
    values = ', '.join(f'{n} = {v:.4g}' for n, v in fit.params.items())
    top.set_title(f'{fit.muscle} ({fit.model}): {values}\nrmse {fit.rmse:.3g} {fit.unit}, '
                  f'r2 {fit.r2:.4f}' + ('' if fit.converged else ', NOT converged'),
                  fontsize=9)
    top.legend(loc='upper right', fontsize=8)
    bottom.plot(fit.t, fit.residuals, '-', color='tab:blue', linewidth=0.6)
    bottom.axhline(0.0, color='0.3', linewidth=0.5)
    bottom.set_ylabel(f'residual ({fit.unit})')
    bottom.set_xlabel('time (s)')
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
