"""The signals of an in-process run (:func:`fes_sim.sim.engine.run`) and the logs they come from.

A run logs the body's state, the muscle torques and every muscle's state and
outputs after each exchange step (:class:`RunLogs`, rows 0..n), and turns
them into a :class:`Result` over the 36 joints and the muscles.
"""

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from fes_sim.body.dynamics import Body
from fes_sim.body.urdf import JOINT_NAMES
from fes_sim.muscle import kernel
from fes_sim.muscle.model import MuscleSet
from fes_sim.scenario import Scenario
from fes_sim.sim.mwave import pulses_of


@dataclass
class Result:
    """Every signal of a run, sampled at each exchange step boundary (n_steps + 1 rows).

    ``effort`` at t_k+1 is the muscle torque applied over the step ending there
    (from the muscle forces at t_k), as the body node stamps it; at t_0 it is
    the torque of the initial forces.
    """

    scenario: Scenario
    t: np.ndarray                  # (n+1,) s
    joint_names: tuple[str, ...]   # the 36 joints, JOINT_NAMES order
    position: np.ndarray           # (n+1, 36) rad
    velocity: np.ndarray           # (n+1, 36) rad/s
    effort: np.ndarray             # (n+1, 36) N m, muscle torque
    muscle_names: tuple[str, ...]
    muscle: dict[str, np.ndarray]  # signal -> (n+1, n_muscles), see wire.fields, with
    #                                'fatigue' (1): fraction of the rested maximal force left;
    #                                'activation' (1): the voluntary activation held over the
    #                                step ending at t (0 without a voluntary drive)
    stimulation: dict[str, np.ndarray]  # pulse_width / intensity / frequency (n+1, n_muscles)
    wall_time_s: float
    # Every muscle's own states (kernel.model_state_labels): (muscle, state, unit)
    # per column of model_states (n+1, n_labels).
    model_state_labels: tuple[tuple[str, str, str], ...] = ()
    model_states: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    # The base's coordinates (n+1, 7: free flyer position m and quaternion x, y, z, w;
    # 1: the vertical pelvis height m; 0: fixed base).
    base_position: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    # With a floor, per foot ('right', 'left'): the floor's wrench on it (n+1, 6),
    # force (N) then moment (N m) about the foot frame's origin (the ankle centre), world
    # axes, z up (fes_sim.body.dynamics.Body.contact_wrenches); empty without a floor.
    contact: dict[str, np.ndarray] = field(default_factory=dict)
    # The same wrenches in the axes of each foot frame ({side}_foot), about its origin: what
    # the body node publishes on fes/contact/{side}_foot (geometry_msgs/WrenchStamped).
    contact_foot: dict[str, np.ndarray] = field(default_factory=dict)
    # Every pulse each muscle received (fes_sim.sim.mwave.Pulses, muscle_names order), for
    # the evoked EMG (fes_sim.sim.mwave.evoked_emg).
    pulses: tuple = ()

    def joint(self, name: str) -> np.ndarray:
        """Position (rad) of one joint against t."""
        return self.position[:, self.joint_names.index(name)]

    def torque(self, name: str) -> np.ndarray:
        """Muscle torque on one joint against t (N m)."""
        return self.effort[:, self.joint_names.index(name)]

    def signal(self, muscle: str, name: str) -> np.ndarray:
        """One muscle signal against t (units as in fes_sim_msgs/MuscleStates; 'fatigue' 1)."""
        return self.muscle[name][:, self.muscle_names.index(muscle)]

    def model_state(self, muscle: str, name: str) -> tuple[np.ndarray, str]:
        """One of a muscle's own states against t, and its unit ('right_quadriceps', 'c_n')."""
        for column, (m, state, unit) in enumerate(self.model_state_labels):
            if m == muscle and state == name:
                return self.model_states[:, column], unit
        known = [s for m, s, _ in self.model_state_labels if m == muscle]
        raise ValueError(f'result: muscle {muscle!r} has no model state {name!r}; '
                         f'its states: {known}')

    @property
    def realtime_factor(self) -> float:
        return float(self.t[-1] / self.wall_time_s) if self.wall_time_s > 0 else float('inf')


class RunLogs(NamedTuple):
    """A run's state after each exchange step, row k at t_k (the order the fused loops take).

    q (n+1, nq), v (n+1, nv): the body's state; tau_free (n+1, n_free),
    tau_held (n+1, n_held) N m: the muscle torques applied over the step
    ending at t_k; states (n+1, n_muscles, kernel.N_STATE), outs (n+1,
    n_muscles, kernel.N_OUT): the muscles' state and outputs.
    """

    q: np.ndarray
    v: np.ndarray
    tau_free: np.ndarray
    tau_held: np.ndarray
    states: np.ndarray
    outs: np.ndarray

    @classmethod
    def empty(cls, body: Body, n_muscles: int, n: int) -> 'RunLogs':
        """Return logs of n steps (n + 1 rows), not yet written."""
        return cls(np.empty((n + 1, body.nq)), np.empty((n + 1, body.nv)),
                   np.empty((n + 1, body.n_free)),
                   np.empty((n + 1, len(body.held_joint_names))),
                   np.empty((n + 1, n_muscles, kernel.N_STATE)),
                   np.empty((n + 1, n_muscles, kernel.N_OUT)))

    def write(self, row: int, q: np.ndarray, v: np.ndarray, tau_free: np.ndarray,
              tau_held: np.ndarray, muscles: MuscleSet) -> None:
        """Write the state at step ``row``."""
        self.q[row] = q
        self.v[row] = v
        self.tau_free[row] = tau_free
        self.tau_held[row] = tau_held
        self.states[row] = muscles.state
        self.outs[row] = muscles.out

    def result(self, scenario: Scenario, body: Body, muscles: MuscleSet,
               wall_time_s: float) -> Result:
        """Return the :class:`Result` of these logs: every joint and muscle signal against t."""
        n = self.q.shape[0] - 1
        n_m = len(scenario.muscle_names)
        n_joints = len(JOINT_NAMES)
        position = np.tile(body.joint_positions(body.initial_state()[0]), (n + 1, 1))
        velocity = np.zeros((n + 1, n_joints))
        effort = np.zeros((n + 1, n_joints))
        base_q, base_v = body.nq - body.n_free, body.nv - body.n_free
        position[:, body.free_joint_index] = self.q[:, base_q:]
        velocity[:, body.free_joint_index] = self.v[:, base_v:]
        effort[:, body.free_joint_index] = self.tau_free
        effort[:, body.held_joint_index] = self.tau_held
        states, outs = self.states, self.outs
        signals = {
            'u': outs[:, :, kernel.OUT_U], 'alpha': states[:, :, kernel.ALPHA],
            'k_c': states[:, :, kernel.K_C], 'f_c': states[:, :, kernel.F_C],
            'eps_c': states[:, :, kernel.EPS_C], 'eps': outs[:, :, kernel.OUT_EPS],
            'length': outs[:, :, kernel.OUT_LENGTH], 'force': outs[:, :, kernel.OUT_FORCE],
            'fatigue': outs[:, :, kernel.OUT_FATIGUE],
            'activation': states[:, :, kernel.VOL]}
        stimulation = {'pulse_width': states[:, :, kernel.PW],
                       'intensity': states[:, :, kernel.AMP],
                       'frequency': states[:, :, kernel.FREQ]}
        labels = tuple(muscles.model_state_labels)
        columns = [(row, column) for row in range(n_m) for _, _, column
                   in kernel.model_states(int(muscles.table[row, kernel.P_FAMILY]))]
        model_states = np.empty((n + 1, len(columns)))
        for j, (row, column) in enumerate(columns):
            model_states[:, j] = states[:, row, column]
        contact, contact_foot = {}, {}
        if body.has_floor:
            world, foot = body.contact_wrenches_both(self.q, self.v)
            contact = {'right': world[:, 0], 'left': world[:, 1]}
            contact_foot = {'right': foot[:, 0], 'left': foot[:, 1]}
        return Result(scenario, np.arange(n + 1) * scenario.step_s, JOINT_NAMES, position,
                      velocity, effort, scenario.muscle_names, signals, stimulation,
                      wall_time_s, labels, model_states, self.q[:, :base_q].copy(), contact,
                      contact_foot, tuple(pulses_of(states, outs, muscles.table)))
