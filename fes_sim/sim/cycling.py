"""A ride: the muscles on their paths, the rider on the crank, stimulation by crank angle.

:func:`run_ride` runs a scenario with a ``cycling`` block (the engine's
:func:`fes_sim.sim.engine.run` hands such a scenario here, chosen once at
set-up). One exchange step k, from t_k to t_k+1, keeps the engine's
parallel scheme with zero-order hold:

1. the timed settings due at t_k and the crank-angle windows at (theta_k,
   omega_k) (:func:`fes_sim.stimulation.crank_angle.pattern_into`) set the
   stimulation held over the step: a closed loop inside the step;
2. the muscles advance with eps, deps/dt of their paths at the joint state
   the crank gives at t_k (hips and knees from the legs' closed-form
   kinematics, :mod:`fes_sim.body.cycling`);
3. the crank advances under the muscle torques tau = R(q_k)^T F_k on the
   four joints, held over the step in joint space
   (:func:`fes_sim.body.cycling.crank.crank_step`), or, isokinetic, at the
   motor's constant speed.

The muscles' work over step k is exactly tau_k . (q(theta_k+1) - q(theta_k))
and each muscle's its force times its moment arms dotted with that
displacement. Per step the ride logs the crank state, the muscles' crank
torque q'^T tau (N m, at the step's start), their power over the step
(W), the load's or the motor's torque, the cumulative works and the
energies: a :class:`RideResult`.

Choice at set-up: :class:`Ride` fixes the crank's advance (a free crank or
isokinetic) from the load, once: the flag :func:`fused_ride_steps` takes
first, a branch that never changes within a run; the load's kind (ergometer
or trike) is no branch at all: one law with the load's constants
(:mod:`fes_sim.body.cycling.load`).
"""

from dataclasses import dataclass, field
from functools import partial
import math
import time
from typing import Callable, Optional

from numba import njit
import numpy as np

from fes_sim.body.cycling.crank import (C_ISO_OMEGA, crank_step, crank_terms,
                                        load_torque_compiled, motor_torque, Rider,
                                        rider_energy, rider_kinematics)
from fes_sim.body.cycling.legs import K_DQH, K_DQK, K_QH, K_QK, N_KIN, RIDER_JOINTS
from fes_sim.body.paths.binding import BodyPaths
from fes_sim.body.paths.kernels import path_strains_into
from fes_sim.muscle import kernel
from fes_sim.muscle.model import MuscleSet
from fes_sim.scenario import Scenario
from fes_sim.sim.fused import apply_events, event_arrays
from fes_sim.sim.result import Result, RunLogs
from fes_sim.stimulation.crank_angle import pattern_into
from fes_sim.stimulation.protocols import Schedule

# Columns of the crank log (RideLogs.crank), row k at t_k.
(CL_THETA, CL_OMEGA, CL_TAU_MUSCLE, CL_POWER_MUSCLE, CL_TAU_LOAD, CL_W_MUSCLE, CL_W_LOAD,
 CL_W_PASSIVE, CL_W_MOTOR, CL_KINETIC, CL_POTENTIAL) = range(11)
N_CL = 11
CRANK_LOG_COLUMNS = ('theta_rad', 'omega_rad_s', 'muscle_torque_n_m', 'muscle_power_w',
                     'load_torque_n_m', 'muscle_work_j', 'load_work_j', 'passive_work_j',
                     'motor_work_j', 'kinetic_energy_j', 'potential_energy_j')
# The knee extensors among the lower-limb muscles (config/lower_limb.yaml; docs/lower_limb.md).
KNEE_EXTENSORS = ('vasti', 'rectus_femoris')
_RPM_PER_RAD_S = 60.0 / (2.0 * math.pi)


@njit(cache=True, nogil=True, inline='always')
def _joint_state(kin, omega, rider_cols, position, velocity, q4, dq4):
    """Write the four rider joints into the 36-joint position and velocity, and q4, dq4."""
    for side in range(2):
        q4[2 * side] = kin[side, K_QH]
        q4[2 * side + 1] = kin[side, K_QK]
        dq4[2 * side] = kin[side, K_DQH]
        dq4[2 * side + 1] = kin[side, K_DQK]
    for j in range(4):
        position[rider_cols[j]] = q4[j]
        velocity[rider_cols[j]] = dq4[j] * omega


@njit(cache=True, nogil=True, inline='always')
def _torques(arms, forces, rider_cols, held, dq4, tau4, tau_held, muscle_crank):
    """Write tau = R^T F on the rider joints and the held ones, and each muscle's crank torque."""
    for j in range(4):
        acc = 0.0
        for i in range(forces.shape[0]):
            acc += arms[i, rider_cols[j]] * forces[i]
        tau4[j] = acc
    for j in range(held.shape[0]):
        acc = 0.0
        for i in range(forces.shape[0]):
            acc += arms[i, held[j]] * forces[i]
        tau_held[j] = acc
    for i in range(forces.shape[0]):
        acc = 0.0
        for j in range(4):
            acc += arms[i, rider_cols[j]] * dq4[j]
        muscle_crank[i] = forces[i] * acc


@njit(cache=True, nogil=True, inline='always')
def _muscle_work(arms, forces, rider_cols, q_old, q_new, positive, negative):
    """Each muscle's work over the step, F r . (q_new - q_old), into its positive or negative sum.

    Returns the total (J).
    """
    total = 0.0
    for i in range(forces.shape[0]):
        acc = 0.0
        for j in range(4):
            acc += arms[i, rider_cols[j]] * (q_new[j] - q_old[j])
        w = forces[i] * acc
        total += w
        if w > 0.0:
            positive[i] += w
        else:
            negative[i] += w
    return total


@njit(cache=True, nogil=True, inline='always')
def _motor_step(theta, theta_new, omega, dt, tau4, legs, crank, scratch):
    """Return the isokinetic motor's step: (motor work J, passive work J, end motor torque N m).

    Both works by Simpson's rule over the step (theta linear in t, the
    muscle torques held): the motor's torque -q'^T (tau + tau_passive - h -
    M q'' omega^2) and the passive crank torque q'^T tau_passive at the
    start, middle and end.
    """
    i0, a0, _, p0, _ = crank_terms(theta, omega, tau4, legs, crank, scratch)
    i1, a1, _, p1, _ = crank_terms(0.5 * (theta + theta_new), omega, tau4, legs, crank,
                                   scratch)
    i2, a2, _, p2, _ = crank_terms(theta_new, omega, tau4, legs, crank, scratch)
    m0, m1, m2 = -i0 * a0, -i1 * a1, -i2 * a2
    span = theta_new - theta
    return span * (m0 + 4.0 * m1 + m2) / 6.0, span * (p0 + 4.0 * p1 + p2) / 6.0, m2


@njit(cache=True, nogil=True, inline='always')
def ride_stimulation(k, theta, omega, lead, pat_rows, pat_start, pat_width, pat_ramp, pat_pw,
                     pat_amp, pat_freq, ev_step, ev_row, ev_pw, ev_amp, ev_freq, ev_next, pw,
                     amp, freq):
    """Write the stimulation held over step k of a ride into pw, amp, freq (all muscles).

    The timed settings due at step k (the schedule as arrays, from
    ``ev_next`` on), then the crank-angle windows at (theta_k rad, omega_k
    rad/s). Returns the next event not yet applied. The engine's loop and
    the stimulator node (:class:`fes_sim.sim.lockstep.ride.RideStimulatorCore`)
    call it alike.
    """
    ev_next = apply_events(k, ev_step, ev_row, ev_pw, ev_amp, ev_freq, ev_next, pw, amp, freq)
    pattern_into(theta, omega, lead, pat_rows, pat_start, pat_width, pat_ramp, pat_pw, pat_amp,
                 pat_freq, pw, amp, freq)
    return ev_next


@njit(cache=True, nogil=True)
def ride_stimulation_step(k, theta, omega, lead, pat_rows, pat_start, pat_width, pat_ramp,
                          pat_pw, pat_amp, pat_freq, ev_step, ev_row, ev_pw, ev_amp, ev_freq,
                          ev_next, pw, amp, freq):
    """:func:`ride_stimulation`, compiled on its own: what the stimulator node calls."""
    return ride_stimulation(k, theta, omega, lead, pat_rows, pat_start, pat_width, pat_ramp,
                            pat_pw, pat_amp, pat_freq, ev_step, ev_row, ev_pw, ev_amp, ev_freq,
                            ev_next, pw, amp, freq)


@njit(cache=True, nogil=True, inline='always')
def ride_body_advance(isokinetic, k, dt, substeps, theta, omega, theta0, forces, arms, q4, dq4,
                      rider_cols, held, legs, crank, kin_new, scratch, q4_new, dq4_new, tau4,
                      tau_held, muscle_crank, positive, negative, works):
    """Advance the crank over step k of a ride: the muscle forces at t_k -> the crank at t_k+1.

    forces (n_m,) N and arms (n_m, 36) m (the paths' moment arms at the
    joint state of t_k, whose four rider joints are q4 (rad) and dq4
    (dq/dtheta)); writes tau4 and tau_held (N m, R^T F on the rider and the
    held joints), each muscle's crank torque into muscle_crank (N m), the
    legs at t_k+1 into kin_new, q4_new, dq4_new, and adds the step's works
    to works (muscles, load, passive, motor; J) and each muscle's to
    positive / negative. Returns (theta rad, omega rad/s at t_k+1, the
    muscles' crank torque N m, their work over the step J, the load's or
    the motor's torque at t_k+1 N m, status: 0 ok, 1 the crank step failed).
    """
    _torques(arms, forces, rider_cols, held, dq4, tau4, tau_held, muscle_crank)
    tau_crank = 0.0
    for j in range(4):
        tau_crank += tau4[j] * dq4[j]
    if isokinetic:
        theta_new = theta0 + crank[C_ISO_OMEGA] * (k + 1) * dt
        omega_new = crank[C_ISO_OMEGA]
        w_load = 0.0
        w_motor, w_passive, load_now = _motor_step(theta, theta_new, omega, dt, tau4, legs,
                                                   crank, scratch)
        err = 0 if math.isfinite(w_motor) and math.isfinite(w_passive) else 1
    else:
        theta_new, omega_new, w_load, w_passive, err = crank_step(
            theta, omega, tau4, legs, crank, dt, substeps, scratch)
        w_motor = 0.0
        load_now = load_torque_compiled(omega_new, crank)
    if err == 0 and rider_kinematics(theta_new, legs, crank, kin_new) != 0:
        err = 1
    if err != 0:
        return theta, omega, tau_crank, 0.0, 0.0, err
    for side in range(2):
        q4_new[2 * side] = kin_new[side, K_QH]
        q4_new[2 * side + 1] = kin_new[side, K_QK]
        dq4_new[2 * side] = kin_new[side, K_DQH]
        dq4_new[2 * side + 1] = kin_new[side, K_DQK]
    w_muscle = _muscle_work(arms, forces, rider_cols, q4, q4_new, positive, negative)
    works[0] += w_muscle
    works[1] += w_load
    works[2] += w_passive
    works[3] += w_motor
    return theta_new, omega_new, tau_crank, w_muscle, load_now, 0


# Entries of the body node's ride output (ride_body_side_joints' ``ride_out``).
RO_TAU_MUSCLE, RO_POWER_MUSCLE, RO_TAU_LOAD = range(3)
N_RO = 3


@njit(cache=True, nogil=True, inline='always')
def _body_scratch(held):
    """Return the work arrays of a ride's body step.

    The rider's kinematics now, after the step and for the solver ((2, N_KIN)
    each), the four leg joints' angles and rates now and after (4,) each, their
    torques (4,) and the held joints' torques (``held``'s length).
    """
    return (np.empty((2, N_KIN)), np.empty((2, N_KIN)), np.empty((2, N_KIN)), np.empty(4),
            np.empty(4), np.empty(4), np.empty(4), np.empty(4), np.empty(held.shape[0]))


@njit(cache=True, nogil=True)
def ride_body_side_joints(isokinetic, k, dt, substeps, crank_state, forces, ints, floats, l0,
                          legs, crank, posture, rider_cols, held, works, positive, negative,
                          arms, joints, muscle_crank, ride_out):
    """Make the body node's step k of a ride: the engine's arithmetic for the crank, one call.

    crank_state (3,): theta (rad), omega (rad/s) at t_k, in place to t_k+1,
    and theta_0; forces (n_m,) N: the muscle forces at t_k. The paths' moment
    arms at the joint state of t_k (into ``arms`` (n_m, 36), kept between
    calls as the engine's loop keeps its own), then
    :func:`ride_body_advance`. Writes the joint state at t_k+1 into
    ``joints`` (3, 37): rows position (rad), velocity (rad/s), effort (the
    muscle torque over the step, N m), the 36 joints of JOINT_NAMES then the
    crank (theta, omega, the muscles' crank torque); each muscle's crank
    torque into muscle_crank (N m) and ride_out (N_RO,): the muscles' crank
    torque (N m), their power over the step (W), the load's or the motor's
    torque at t_k+1 (N m). works, positive, negative: as ride_body_advance's.
    Returns 0 ok, 1 the crank step failed (not finite, a leg out of reach), 2
    the muscle paths failed; on an error nothing has changed but ``arms``.
    """
    theta = crank_state[0]
    omega = crank_state[1]
    theta0 = crank_state[2]
    n_m = l0.shape[0]
    n_j = posture.shape[0]
    kin, kin_new, scratch, q4, dq4, q4_new, dq4_new, tau4, tau_held = _body_scratch(held)
    if rider_kinematics(theta, legs, crank, kin) != 0:
        return 1
    position = posture.copy()
    velocity = np.zeros(n_j)
    _joint_state(kin, omega, rider_cols, position, velocity, q4, dq4)
    if path_strains_into(ints, floats, l0, position, velocity, np.empty(n_m), np.empty(n_m),
                         arms, np.empty(n_m), np.empty(n_m)) != 0:
        return 2
    pos_w = positive.copy()
    neg_w = negative.copy()
    step_works = works.copy()
    theta_new, omega_new, tau_crank, w_muscle, load_now, err = ride_body_advance(
        isokinetic, k, dt, substeps, theta, omega, theta0, forces, arms, q4, dq4, rider_cols,
        held, legs, crank, kin_new, scratch, q4_new, dq4_new, tau4, tau_held, muscle_crank,
        pos_w, neg_w, step_works)
    if err != 0:
        return 1
    positive[:] = pos_w
    negative[:] = neg_w
    works[:] = step_works
    crank_state[0] = theta_new
    crank_state[1] = omega_new
    for j in range(n_j):
        joints[0, j] = posture[j]
        joints[1, j] = 0.0
    for j in range(4):
        joints[0, rider_cols[j]] = q4_new[j]
        joints[1, rider_cols[j]] = dq4_new[j] * omega_new
        joints[2, rider_cols[j]] = tau4[j]
    for j in range(held.shape[0]):
        joints[2, held[j]] = tau_held[j]
    joints[0, n_j] = theta_new
    joints[1, n_j] = omega_new
    joints[2, n_j] = tau_crank
    ride_out[RO_TAU_MUSCLE] = tau_crank
    ride_out[RO_POWER_MUSCLE] = w_muscle / dt
    ride_out[RO_TAU_LOAD] = load_now
    return 0


@njit(cache=True, nogil=True)
def fused_ride_steps(isokinetic, k_start, k_stop, dt, substeps, state, table, pw, amp, freq,
                     out, theta, omega, works, legs, crank, ints, floats, l0, posture,
                     rider_cols, free_slots, held, pat_rows, pat_start, pat_width, pat_ramp,
                     pat_pw, pat_amp, pat_freq, lead, theta0, ev_step, ev_row, ev_pw, ev_amp,
                     ev_freq, ev_next, q_log, v_log, tf_log, th_log, state_log, out_log,
                     crank_log, muscle_log, positive, negative, log):
    """Run steps k_start..k_stop-1 of a ride (module docstring) in one compiled loop.

    ``isokinetic``: the crank's advance, fixed for a run (False: a free crank,
    ergometer or trike; True: theta = theta0 + omega t, the load torque logged
    the motor's); the other arguments are :meth:`Ride.loop_arguments`'. ``works``
    (4,): cumulative muscle, load, passive and motor work (J), in place.
    Returns (steps done, muscle error code, crank error code, next event,
    theta, omega).
    """
    n_m = l0.shape[0]
    n_j = posture.shape[0]
    position = posture.copy()
    velocity = np.zeros(n_j)
    eps = np.empty(n_m)
    deps = np.empty(n_m)
    lengths = np.empty(n_m)
    rates = np.empty(n_m)
    arms = np.zeros((n_m, n_j))
    forces = np.empty(n_m)
    kin, kin_new, scratch, q4, dq4, q4_new, dq4_new, tau4, tau_held = _body_scratch(held)
    muscle_crank = np.empty(n_m)
    if rider_kinematics(theta, legs, crank, kin) != 0:
        return k_start, 0, 1, ev_next, theta, omega
    for k in range(k_start, k_stop):
        ev_next = ride_stimulation(k, theta, omega, lead, pat_rows, pat_start, pat_width,
                                   pat_ramp, pat_pw, pat_amp, pat_freq, ev_step, ev_row, ev_pw,
                                   ev_amp, ev_freq, ev_next, pw, amp, freq)
        forces[:] = out[:, kernel.OUT_FORCE]
        _joint_state(kin, omega, rider_cols, position, velocity, q4, dq4)
        status = path_strains_into(ints, floats, l0, position, velocity, eps, deps, arms,
                                   lengths, rates)
        if status != 0:
            eps[:] = np.nan
        code = kernel.step(state, table, pw, amp, freq, eps, deps, k * dt, dt, out)
        if code != 0:
            return k, code, 0, ev_next, theta, omega
        theta_new, omega_new, tau_crank, w_muscle, load_now, err = ride_body_advance(
            isokinetic, k, dt, substeps, theta, omega, theta0, forces, arms, q4, dq4,
            rider_cols, held, legs, crank, kin_new, scratch, q4_new, dq4_new, tau4, tau_held,
            muscle_crank, positive, negative, works)
        if err != 0:
            return k, 0, err, ev_next, theta, omega
        theta = theta_new
        omega = omega_new
        kin, kin_new = kin_new, kin
        if log:
            row = k + 1
            for j in range(free_slots.shape[0]):
                q_log[row, j] = q4_new[free_slots[j]]
                v_log[row, j] = dq4_new[free_slots[j]] * omega
                tf_log[row, j] = tau4[free_slots[j]]
            th_log[row] = tau_held
            state_log[row] = state
            out_log[row] = out
            kinetic, potential = rider_energy(theta, omega, legs, crank, scratch)
            c = crank_log[row]
            c[CL_THETA] = theta
            c[CL_OMEGA] = omega
            c[CL_TAU_MUSCLE] = tau_crank
            c[CL_POWER_MUSCLE] = w_muscle / dt
            c[CL_TAU_LOAD] = load_now
            c[CL_W_MUSCLE] = works[0]
            c[CL_W_LOAD] = works[1]
            c[CL_W_PASSIVE] = works[2]
            c[CL_W_MOTOR] = works[3]
            c[CL_KINETIC] = kinetic
            c[CL_POTENTIAL] = potential
            muscle_log[row] = muscle_crank
    return k_stop, 0, 0, ev_next, theta, omega


@dataclass
class RideResult(Result):
    """A ride's :class:`Result` with the crank's signals (n + 1 rows, as ``t``).

    crank_angle (rad, unwrapped), cadence_rpm, crank_torque_muscles (N m,
    the muscles' torque about the crank over the step ending at t, at its
    start), power_w (the muscles' mean power over that step, W),
    crank_torque_load (N m: the load's, or the isokinetic motor's), distance_m,
    muscle_crank_torque (n + 1, n_muscles) N m each muscle's part of
    crank_torque_muscles, works (J, cumulative, CRANK_LOG_COLUMNS' work and
    energy columns by name), muscle_positive_work_j and
    muscle_negative_work_j (n_muscles,) each muscle's sums of its positive
    and negative step works over the ride, isokinetic.
    """

    crank_angle: np.ndarray = field(default_factory=lambda: np.zeros(0))
    cadence_rpm: np.ndarray = field(default_factory=lambda: np.zeros(0))
    crank_torque_muscles: np.ndarray = field(default_factory=lambda: np.zeros(0))
    power_w: np.ndarray = field(default_factory=lambda: np.zeros(0))
    crank_torque_load: np.ndarray = field(default_factory=lambda: np.zeros(0))
    distance_m: np.ndarray = field(default_factory=lambda: np.zeros(0))
    muscle_crank_torque: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    works: dict = field(default_factory=dict)
    muscle_positive_work_j: np.ndarray = field(default_factory=lambda: np.zeros(0))
    muscle_negative_work_j: np.ndarray = field(default_factory=lambda: np.zeros(0))
    isokinetic: bool = False

    def window(self, last_s: Optional[float] = None) -> slice:
        """Return the rows of the last ``last_s`` seconds (all rows: None)."""
        if last_s is None:
            return slice(1, len(self.t))
        start = int(np.searchsorted(self.t, self.t[-1] - last_s - 1e-12))
        return slice(max(1, start), len(self.t))

    def mean_power_w(self, last_s: Optional[float] = None) -> float:
        """Return the muscles' mean power (W) over the last ``last_s`` s (None: the whole ride)."""
        return float(np.mean(self.power_w[self.window(last_s)]))

    def mean_cadence_rpm(self, last_s: Optional[float] = None) -> float:
        """Return the mean cadence (rpm) over the last ``last_s`` s (None: the whole ride)."""
        rows = self.window(last_s)
        span = self.t[rows.stop - 1] - self.t[rows.start - 1]
        turned = self.crank_angle[rows.stop - 1] - self.crank_angle[rows.start - 1]
        return float(turned / span * _RPM_PER_RAD_S)

    def positive_work_share(self, anatomy: tuple[str, ...] = KNEE_EXTENSORS) -> float:
        """Return the share (0-1) of the muscles' positive work done by the muscles ``anatomy``.

        ``anatomy``: muscle names without their side (default: the knee
        extensors, vasti and rectus femoris).
        """
        total = float(np.sum(self.muscle_positive_work_j))
        if total <= 0.0:
            return 0.0
        chosen = sum(w for n, w in zip(self.muscle_names, self.muscle_positive_work_j)
                     if n.split('_', 1)[1] in anatomy)
        return float(chosen / total)

    def summary(self, last_s: Optional[float] = None) -> dict:
        """Return mean power and cadence, works and each muscle's work, for reports."""
        return {
            'mean_power_w': self.mean_power_w(last_s),
            'mean_cadence_rpm': self.mean_cadence_rpm(last_s),
            'distance_m': float(self.distance_m[-1]),
            'knee_extensor_positive_work_share': self.positive_work_share(),
            'works_j': {k: float(v[-1]) for k, v in self.works.items()},
            'muscle_positive_work_j': dict(zip(self.muscle_names,
                                               map(float, self.muscle_positive_work_j))),
            'muscle_negative_work_j': dict(zip(self.muscle_names,
                                               map(float, self.muscle_negative_work_j))),
        }


class Ride:
    """A ride's set-up, once: the rider, the muscles' paths bound to its body, the loop.

    ``rider`` (:class:`fes_sim.body.cycling.crank.Rider`), ``muscles`` (all
    of the scenario's, relaxed at the start posture, their strains
    ``start_eps``), ``theta``, ``omega`` (the crank at t = 0), ``loop``
    (:func:`fused_ride_steps` with the load's crank advance), ``path_terms`` (the
    compiled paths' ints, floats and rest lengths L0 (n_muscles,) m).
    """

    def __init__(self, scenario: Scenario) -> None:
        if scenario.cycling is None:
            raise ValueError('ride: the scenario has no cycling block')
        self.scenario = scenario
        config = scenario.cycling
        self.rider = Rider(config, scenario.body)
        body = self.rider.body
        paths = BodyPaths(scenario.geometry, body)
        ints, floats, l0 = paths.path_terms[:3]
        self.path_terms = (ints, floats, l0)
        self.held = body.held_joint_index
        self.isokinetic = config.load.isokinetic
        self.theta = float(config.start_angle_rad)
        self.omega = float(config.load.isokinetic_rad_s if self.isokinetic
                           else config.start_cadence_rad_s)
        position, velocity = self.rider.joint_state(self.theta, self.omega)
        eps, _ = paths.kinematics_of_joints(position, velocity)
        self.start_eps = eps
        self.muscles = MuscleSet(scenario.muscle_names, scenario.muscle_params, eps=eps)
        self.pattern = scenario.crank_pattern.arrays(scenario.muscle_names)
        self.schedule = Schedule(scenario.stimulation)
        self.loop = partial(fused_ride_steps, self.isokinetic)

    def run(self, duration_s: Optional[float] = None,
            progress: Optional[Callable[[float, float], None]] = None) -> RideResult:
        """Run the ride (the scenario's duration, or ``duration_s``) and return its signals.

        ValueError if a muscle step or the crank fails (naming what and when).
        """
        scenario = self.scenario
        dt = scenario.step_s
        n = scenario.n_steps if duration_s is None else int(round(duration_s / dt))
        muscles, rider, body = self.muscles, self.rider, self.rider.body
        n_m = len(muscles)
        logs = RunLogs.empty(body, n_m, n)
        crank_log = np.zeros((n + 1, N_CL))
        muscle_log = np.zeros((n + 1, n_m))
        positive, negative = np.zeros(n_m), np.zeros(n_m)
        works = np.zeros(4)
        theta, omega = self.theta, self.omega
        self._write_start(logs, crank_log, muscle_log, theta, omega)
        events = event_arrays(self.schedule, dt, muscles.names)
        ev_next = 0
        report_every = max(1, int(round(1.0 / dt)))
        start = time.perf_counter()
        ints, floats, l0 = self.path_terms
        for k0 in range(0, n, report_every):
            k1 = min(n, k0 + report_every)
            done, code, err, ev_next, theta, omega = self.loop(
                k0, k1, dt, body.config.substeps, muscles.state, muscles.table,
                muscles.pulse_width, muscles.intensity, muscles.frequency, muscles.out, theta,
                omega, works, rider.legs, rider.crank, ints, floats, l0, rider.posture,
                rider.rider_columns, rider.free_slots, self.held, *self.pattern,
                scenario.crank_pattern.lead_s, self.theta, *events, ev_next, *logs, crank_log,
                muscle_log, positive, negative, True)
            self.raise_step_error(muscles, code, err, done, theta, omega)
            if progress is not None:
                progress(k1 * dt, time.perf_counter() - start)
        wall = time.perf_counter() - start
        base = logs.result(scenario, body, muscles, wall)
        theta_log = crank_log[:, CL_THETA]
        load = scenario.cycling.load
        return RideResult(
            **vars(base), crank_angle=theta_log.copy(),
            cadence_rpm=crank_log[:, CL_OMEGA] * _RPM_PER_RAD_S,
            crank_torque_muscles=crank_log[:, CL_TAU_MUSCLE].copy(),
            power_w=crank_log[:, CL_POWER_MUSCLE].copy(),
            crank_torque_load=crank_log[:, CL_TAU_LOAD].copy(),
            distance_m=(theta_log - theta_log[0]) * load.distance_per_rad_m,
            muscle_crank_torque=muscle_log,
            works={name: crank_log[:, col].copy() for name, col in (
                ('muscles', CL_W_MUSCLE), ('load', CL_W_LOAD), ('passive', CL_W_PASSIVE),
                ('motor', CL_W_MOTOR), ('kinetic', CL_KINETIC), ('potential', CL_POTENTIAL))},
            muscle_positive_work_j=positive, muscle_negative_work_j=negative,
            isokinetic=self.isokinetic)

    def raise_step_error(self, muscles: MuscleSet, code: int, err: int, done: int,
                         theta: float, omega: float) -> None:
        """Raise the ValueError of a loop's failed step (muscle ``code``, crank ``err``), if any.

        ``done``: the steps done; theta (rad), omega (rad/s): the crank then.
        """
        dt = self.scenario.step_s
        if code:
            position, velocity = self.rider.joint_state(theta, omega)
            eps, deps = BodyPaths(self.scenario.geometry,
                                  self.rider.body).kinematics_of_joints(position, velocity)
            muscles.raise_step_error(code, done * dt, dt, eps, deps)
        if err:
            raise ValueError(f'ride: the crank step failed at t = {done * dt:g} s '
                             f'(theta {theta:g} rad, omega {omega:g} rad/s: not finite '
                             f'or a leg out of reach)')

    def start_outputs(self) -> 'RideStart':
        """Return the ride's outputs at t = 0: the crank and the relaxed muscles' torques.

        What row 0 of the engine's logs holds and the body node publishes
        stamped 0 (:class:`RideStart`).
        """
        rider, muscles = self.rider, self.muscles
        theta, omega = self.theta, self.omega
        forces = muscles.force
        position, _ = rider.joint_state(theta, 0.0)
        ints, floats, l0 = self.path_terms
        arms = np.zeros((len(l0), len(position)))
        eps, deps = np.empty(len(l0)), np.empty(len(l0))
        path_strains_into(ints, floats, l0, position, np.zeros(len(position)), eps, deps, arms,
                          np.empty(len(l0)), np.empty(len(l0)))
        kin = rider.kinematics(theta)
        dq4 = np.array([kin[0, K_DQH], kin[0, K_DQK], kin[1, K_DQH], kin[1, K_DQK]])
        tau4 = arms[:, rider.rider_columns].T @ forces
        tau_crank = float(tau4 @ dq4)
        if self.isokinetic:
            load = motor_torque(theta, omega, tau4, rider.legs, rider.crank,
                                np.empty((2, N_KIN)))
        else:
            load = self.scenario.cycling.load.torque(omega)
        q, v = rider.body_q(theta, omega)
        return RideStart(q=q, v=v, tau_free=tau4[rider.free_slots],
                         tau_held=arms[:, self.held].T @ forces, tau_crank=tau_crank,
                         power_w=tau_crank * omega, load_torque=float(load),
                         muscle_crank=forces * (arms[:, rider.rider_columns] @ dq4))

    def _write_start(self, logs: RunLogs, crank_log: np.ndarray, muscle_log: np.ndarray,
                     theta: float, omega: float) -> None:
        """Row 0 of the logs: the crank and the relaxed muscles at t = 0."""
        start = self.start_outputs()
        logs.write(0, start.q, start.v, start.tau_free, start.tau_held, self.muscles)
        kinetic, potential = self.rider.energy(theta, omega)
        row = crank_log[0]
        row[CL_THETA], row[CL_OMEGA] = theta, omega
        row[CL_TAU_MUSCLE] = start.tau_crank
        row[CL_POWER_MUSCLE] = start.power_w
        row[CL_TAU_LOAD] = start.load_torque
        row[CL_KINETIC], row[CL_POTENTIAL] = kinetic, potential
        muscle_log[0] = start.muscle_crank


@dataclass(frozen=True)
class RideStart:
    """A ride's outputs at t = 0 (:meth:`Ride.start_outputs`).

    q, v: the body's free joints (rad, rad/s); tau_free, tau_held: the relaxed
    muscles' torques on the free and held joints (N m); tau_crank: theirs about
    the crank (N m); power_w: tau_crank omega_0 (W); load_torque: the load's
    or the motor's (N m); muscle_crank (n_muscles,): each muscle's crank
    torque (N m).
    """

    q: np.ndarray
    v: np.ndarray
    tau_free: np.ndarray
    tau_held: np.ndarray
    tau_crank: float
    power_w: float
    load_torque: float
    muscle_crank: np.ndarray


def run_ride(scenario: Scenario, duration_s: Optional[float] = None,
             progress: Optional[Callable[[float, float], None]] = None) -> RideResult:
    """Run a ride (a scenario with a ``cycling`` block) in process: :meth:`Ride.run`."""
    return Ride(scenario).run(duration_s, progress)


__all__ = ['CRANK_LOG_COLUMNS', 'fused_ride_steps', 'KNEE_EXTENSORS',
           'Ride', 'RideResult', 'RIDER_JOINTS', 'run_ride']
