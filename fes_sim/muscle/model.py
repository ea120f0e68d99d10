"""A set of muscles of any model families advanced together: the muscle step used everywhere.

:class:`MuscleSet` holds the per-channel stimulation setting (held until
changed), the model state and the outputs of the latest step. Its
:meth:`MuscleSet.step` is the one step function that the in-process engine and
the muscle node both call.

Example (isometric fused tetanus of a quadriceps, 1 s)::

    muscles = MuscleSet(['right_quadriceps'], [muscle_params('quadriceps')])
    muscles.set_stimulation(['right_quadriceps'], [450e-6], [0.08], [50.0])
    for k in range(1000):
        muscles.step(k * 1e-3, 1e-3, eps=[0.0], deps=[0.0])
    print(muscles.f_c)
"""

from typing import Sequence

import numpy as np

from fes_sim.muscle import kernel
from fes_sim.muscle.family import FamilyParams, pack

_LIMIT_COLUMNS = {'pulse_width': kernel.P_PW_MAX, 'intensity': kernel.P_I_MAX,
                  'frequency': kernel.P_F_MAX}
_UNITS = {'pulse_width': 's', 'intensity': 'A', 'frequency': 'Hz', 'eps': '',
          'deps': '1/s'}


class MuscleSet:
    """Muscles named ``names`` with parameters ``params`` (one per name, any families)."""

    def __init__(self, names: Sequence[str], params: Sequence[FamilyParams],
                 eps: 'Sequence[float] | None' = None) -> None:
        names = list(names)
        if len(names) != len(params):
            raise ValueError(f'muscles: {len(names)} names but {len(params)} parameter sets')
        if len(set(names)) != len(names):
            raise ValueError(f'muscles: duplicated name in {names}')
        for name in names:
            if not isinstance(name, str) or not name:
                raise ValueError(f'muscles: a name must be a non-empty string, got {name!r}')
        self.names = names
        self.params = [p.validated() for p in params]
        self.table = pack(self.params)
        self._index = {name: i for i, name in enumerate(names)}
        n = len(names)
        self.pulse_width = np.zeros(n)
        self.intensity = np.zeros(n)
        self.frequency = np.zeros(n)
        self.out = np.zeros((n, kernel.N_OUT))
        self.state = np.zeros((n, kernel.N_STATE))
        self.families = tuple(p.family for p in self.params)
        self.model_state_labels = tuple(kernel.model_state_labels(names, self.table))
        self.reset(eps)

    def __len__(self) -> int:
        return len(self.names)

    def index(self, name: str) -> int:
        """Row of muscle ``name`` (ValueError if unknown)."""
        try:
            return self._index[name]
        except KeyError:
            raise ValueError(f'channel {name!r} unknown; known: {self.names}') from None

    def reset(self, eps: 'Sequence[float] | None' = None) -> None:
        """Relax and rest every muscle at strain ``eps`` (default 0).

        No force, stimulation off, no fatigue: each muscle as its family starts.
        """
        n = len(self.names)
        eps_arr = np.zeros(n) if eps is None else self._as_input('eps', eps)
        self.state[:] = kernel.initial_state(self.table, eps_arr)
        self.pulse_width[:] = 0.0
        self.intensity[:] = 0.0
        self.frequency[:] = 0.0
        self.out[:] = kernel.initial_outputs(self.table, eps_arr)

    def set_stimulation(self, channels: Sequence[str], pulse_width: Sequence[float],
                        intensity: Sequence[float], frequency: Sequence[float]) -> None:
        """Hold a new setting on ``channels`` (pw s, intensity A, frequency Hz, 0 = off).

        All or nothing: any bad value raises ValueError naming the channel and
        field, and no channel changes.
        """
        channels = list(channels)
        values = {'pulse_width': pulse_width, 'intensity': intensity, 'frequency': frequency}
        arrays = {}
        for field, data in values.items():
            arr = np.asarray(data, dtype=float).reshape(-1)
            if arr.shape[0] != len(channels):
                raise ValueError(f'stimulation: {field} has {arr.shape[0]} values for '
                                 f'{len(channels)} channels')
            arrays[field] = arr
        if len(set(channels)) != len(channels):
            raise ValueError(f'stimulation: duplicated channel in {channels}')
        rows = [self.index(name) for name in channels]
        for field, arr in arrays.items():
            limits = self.table[rows, _LIMIT_COLUMNS[field]]
            bad = ~(np.isfinite(arr) & (arr >= 0.0) & (arr <= limits))
            if bad.any():
                j = int(np.flatnonzero(bad)[0])
                raise ValueError(f'stimulation: {field} of {channels[j]} = {float(arr[j])!r} '
                                 f'{_UNITS[field]} outside [0, {limits[j]:g}]')
        self.pulse_width[rows] = arrays['pulse_width']
        self.intensity[rows] = arrays['intensity']
        self.frequency[rows] = arrays['frequency']

    def set_activation(self, activation: Sequence[float]) -> None:
        """Hold each muscle's voluntary activation (1, in [0, 1]) over the next steps.

        ValueError names the muscle of a value that is not finite or outside
        [0, 1]; nothing changes then. How each family takes it: docs/emg.md.
        """
        arr = self._as_input('activation', activation)
        bad = ~(np.isfinite(arr) & (arr >= 0.0) & (arr <= 1.0))
        if bad.any():
            j = int(np.flatnonzero(bad)[0])
            raise ValueError(f'activation of {self.names[j]} = {float(arr[j])!r} is outside '
                             '[0, 1]')
        self.state[:, kernel.VOL] = arr

    def step(self, t0: float, dt: float, eps: Sequence[float], deps: Sequence[float]) -> None:
        """Advance all muscles from t0 to t0 + dt (s) under the held stimulation.

        eps (1): each muscle's strain (L - L0)/L0 at t0; deps (1/s): its rate,
        held over the step (isometric: 0). ValueError names a bad input; the
        state is then unchanged.
        """
        eps_arr = self._as_input('eps', eps)
        deps_arr = self._as_input('deps', deps)
        code = kernel.step(self.state, self.table, self.pulse_width, self.intensity,
                           self.frequency, eps_arr, deps_arr, float(t0), float(dt), self.out)
        if code:
            self.raise_step_error(code, t0, dt, eps_arr, deps_arr)

    def _as_input(self, field: str, data: Sequence[float]) -> np.ndarray:
        arr = data if isinstance(data, np.ndarray) and data.dtype == np.float64 else \
            np.asarray(data, dtype=float)
        if arr.shape != (len(self.names),):
            raise ValueError(f'muscles: {field} must have shape ({len(self.names)},), '
                             f'got {arr.shape}')
        return arr

    def raise_step_error(self, code: int, t0: float, dt: float, eps: np.ndarray,
                         deps: np.ndarray) -> None:
        """Raise the ValueError that names what a failed compiled step (``code``) met."""
        row, field = kernel.decode_error(code)
        if field == 'time':
            raise ValueError(f'muscle step: t0 = {float(t0)!r} s and dt = {float(dt)!r} s '
                             'must be finite, dt > 0')
        name = self.names[row]
        if field == 'state':
            raise ValueError(f'muscle step: state of {name} became non-finite; inputs were '
                             f'eps = {float(eps[row])!r}, deps = {float(deps[row])!r} 1/s')
        value = {'pulse_width': self.pulse_width, 'intensity': self.intensity,
                 'frequency': self.frequency, 'eps': eps, 'deps': deps}[field][row]
        raise ValueError(f'muscle step: {field} of {name} = {float(value)!r} {_UNITS[field]} '
                         'is not admissible')

    # Views of the state and outputs (shape (n,)), valid after each step.
    @property
    def k_c(self) -> np.ndarray:
        """Active stiffness (N/m; DEMAR, 0 for the Ding families)."""
        return self.state[:, kernel.K_C]

    @property
    def f_c(self) -> np.ndarray:
        """Contractile force (N; DEMAR F_c, Ding F)."""
        return self.state[:, kernel.F_C]

    @property
    def eps_c(self) -> np.ndarray:
        """Relative length of the contractile element (1; DEMAR, 0 for the Ding families)."""
        return self.state[:, kernel.EPS_C]

    @property
    def alpha(self) -> np.ndarray:
        """Recruitment-like factor of the latest pulse (0..1; models.SIGNAL_MEANING)."""
        return self.state[:, kernel.ALPHA]

    @property
    def u(self) -> np.ndarray:
        """Command u at the end of the latest step (1/s; DEMAR, 0 for the Ding families)."""
        return self.out[:, kernel.OUT_U]

    @property
    def eps(self) -> np.ndarray:
        """Muscle strain (L - L0)/L0 at the end of the latest step (1)."""
        return self.out[:, kernel.OUT_EPS]

    @property
    def length(self) -> np.ndarray:
        """Muscle length L0 (1 + eps) (m)."""
        return self.out[:, kernel.OUT_LENGTH]

    @property
    def force(self) -> np.ndarray:
        """Total force of every family, N (DEMAR: eq. 5; Ding: F)."""
        return self.out[:, kernel.OUT_FORCE]

    @property
    def activation(self) -> np.ndarray:
        """Voluntary activation held over the latest step (1; 0 without a voluntary drive)."""
        return self.state[:, kernel.VOL]

    @property
    def fatigue(self) -> np.ndarray:
        """Fraction of the rested maximal force each muscle can still produce (1 = rested)."""
        return self.out[:, kernel.OUT_FATIGUE]

    @property
    def model_states(self) -> np.ndarray:
        """Every muscle's own states, flat (a new array).

        Labelled by :attr:`model_state_labels`: (muscle, state, unit) each.
        """
        dst = np.empty(len(self.model_state_labels))
        kernel.model_states_into(self.state, self.table, dst)
        return dst

    def model_states_into(self, dst: np.ndarray) -> None:
        """Write :attr:`model_states` into ``dst`` (len(model_state_labels),), compiled."""
        kernel.model_states_into(self.state, self.table, dst)

    def fatigue_into(self, dst: np.ndarray) -> None:
        """Write :attr:`fatigue` into ``dst`` (n,), compiled."""
        kernel.fatigue_into(self.out, dst)

    def signals_into(self, dst: np.ndarray) -> None:
        """Write every published signal into ``dst`` (9, n), one compiled copy.

        One row per name of :data:`fes_sim.muscle.kernel.SIGNALS`, in that order.
        """
        kernel.signals_into(self.state, self.out, dst)

    def snapshot(self) -> dict[str, np.ndarray]:
        """Return copies of every published signal, keyed as in fes_sim_msgs/MuscleStates."""
        return {'u': self.u.copy(), 'alpha': self.alpha.copy(), 'k_c': self.k_c.copy(),
                'f_c': self.f_c.copy(), 'eps_c': self.eps_c.copy(), 'eps': self.eps.copy(),
                'length': self.length.copy(), 'force': self.force.copy(),
                'fatigue': self.fatigue.copy(), 'activation': self.activation.copy()}
