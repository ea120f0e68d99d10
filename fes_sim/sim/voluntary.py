"""The voluntary drives of a scenario's muscles, step by step: EMG excitation to activation.

At exchange step k (t_k to t_k+1) each muscle with a ``voluntary`` block
gets the activation a(t_k) of :mod:`fes_sim.muscle.emg.activation` from its
excitation e(t_k) (:meth:`fes_sim.muscle.emg.voluntary.Voluntary.excitation_at`),
clipped to [0, 1], held over the step like a stimulation setting; muscles
without one get 0. The same arithmetic serves the engine and the muscle
nodes (:class:`fes_sim.sim.lockstep.cores.MuscleCore`), so a co-simulation
equals the engine. EMG from a topic (:mod:`fes_sim.muscle.emg.stream`) is
the muscle nodes' alone: given the node's :class:`EmgStreams`, a topic drive
takes its excitation from what has arrived; the engine, which has no topic,
refuses it.
"""

import numpy as np

from fes_sim.muscle.emg.activation import NeuralActivation
from fes_sim.muscle.emg.stream import EmgStreams
from fes_sim.scenario import Scenario


class VoluntaryDrives:
    """The activation of every scenario muscle (muscle_names order), one exchange step a call."""

    def __init__(self, scenario: Scenario, streams: 'EmgStreams | None' = None) -> None:
        self.drives = list(scenario.voluntary) or [None] * len(scenario.muscle_names)
        self.streams = streams
        for drive in self.drives:
            if drive is not None and drive.topic is not None and (
                    streams is None or drive.muscle not in streams.channels):
                raise ValueError(f'scenario.muscles.{drive.muscle}.voluntary.topic: EMG from a '
                                 f'topic ({drive.topic!r}) reaches only the muscle nodes of '
                                 'the co-simulation (fes-sim run); the engine has no topic: '
                                 'give the EMG as a file')
        self.rows = np.array([m for m, d in enumerate(self.drives) if d is not None],
                             dtype=np.int64)
        self.recursion = NeuralActivation([self.drives[m].activation for m in self.rows],
                                          scenario.step_s)
        self.activation = np.zeros(len(self.drives))

    def step(self, t0: float) -> np.ndarray:
        """Return each muscle's activation (1) over the step starting at t0 (s)."""
        e = np.array([self.streams.excitation_at(self.drives[m].muscle, t0)
                      if self.drives[m].topic is not None else self.drives[m].excitation_at(t0)
                      for m in self.rows])
        a = self.recursion.step(e)
        self.activation[self.rows] = np.clip(a, 0.0, 1.0)
        return self.activation
