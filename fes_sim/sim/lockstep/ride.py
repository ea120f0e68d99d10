"""The lockstep participants of a ride (a scenario with a ``cycling`` block, docs/cycling.md).

The ride's step (:mod:`fes_sim.sim.cycling`) split over the nodes, each side
the very compiled function the engine's loop calls, so that a co-simulated
ride equals :func:`fes_sim.sim.cycling.run_ride` bit for bit:

- the stimulator (:class:`RideStimulatorCore`) reads the crank angle and
  speed of the joint state stamped t_k and holds the timed settings due at
  t_k and the crank-angle windows there
  (:func:`fes_sim.sim.cycling.ride_stimulation_step`): a closed loop inside
  the lockstep, one Stimulation of every muscle per step;
- the muscles (:class:`fes_sim.sim.lockstep.cores.MuscleCore` on
  :func:`ride_muscle_coupling`) step on the paths at the joint state of t_k,
  as on any body;
- the body (:class:`RideBodyCore`) advances the crank under the muscle
  forces at t_k (:func:`fes_sim.sim.cycling.ride_body_side_joints`) and
  writes the joint state of the 36 joints and the ``crank``
  (:data:`RIDE_JOINT_NAMES`) with the ride's signals (cadence, torques,
  power, distance, each muscle's crank torque).
"""

import math
from typing import Sequence

import numpy as np

from fes_sim.body.cycling.crank import C_CX, C_CZ, C_E0X, C_E0Z, C_GX, C_GZ, C_R
from fes_sim.body.kinematics import JointTransforms
from fes_sim.body.paths.binding import BodyPaths
from fes_sim.body.urdf import JOINT_NAMES
from fes_sim.muscle import kernel
from fes_sim.muscle.model import MuscleSet
from fes_sim.scenario import Scenario
from fes_sim.sim.coupling.paths import path_muscle_side_joints, PathCoupling
from fes_sim.sim.cycling import (N_RO, Ride, ride_body_side_joints, ride_stimulation_step,
                                 RO_POWER_MUSCLE, RO_TAU_LOAD, RO_TAU_MUSCLE)
from fes_sim.sim.fused import event_arrays
from fes_sim.sim.lockstep.cores import BodyCore, StimulationOutput
from fes_sim.sim.lockstep.step_time import StepTime

# The joint a ride adds to the body's joint state: the crank (position rad, unwrapped;
# velocity rad/s; effort: the muscles' torque about it, N m), after the 36 joints.
CRANK_JOINT = 'crank'
RIDE_JOINT_NAMES = tuple(JOINT_NAMES) + (CRANK_JOINT,)
CRANK_COLUMN = len(JOINT_NAMES)
_RPM_PER_RAD_S = 60.0 / (2.0 * math.pi)
# The compiled functions a ride's nodes call (what they call is compiled into them):
# fes-sim run says so when numba's cache does not hold them yet
# (fes_sim.numba_cache.kernels_cached).
RIDE_NODE_KERNELS = (path_muscle_side_joints, ride_body_side_joints, ride_stimulation_step,
                     kernel.step, kernel.signals_into)


# The frames a ride adds to the body's (tf): the crank, turning with the right crank arm
# (its x axis along the arm, from the crank centre to the right pedal), and a pedal at the
# end of each arm, rigid on it; the pedal IMU sits in the right pedal's frame.
CRANK_FRAME = 'crank'
PEDAL_FRAMES = {'right': 'right_pedal', 'left': 'left_pedal'}
IMU_FRAME = PEDAL_FRAMES['right']


class RideFrames:
    """The crank's and the pedals' frames of a ride, and what an IMU on the right pedal reads.

    ``crank_translation`` (m): the crank centre in the pelvis frame (the
    pelvis -> crank transform moves only in its rotation, about the pelvis y
    axis by theta + the arm's angle at theta = 0); ``pedals``: (child frame,
    translation in the crank frame, m) of each pedal, the right at +r along
    the arm, the left at -r (half a turn later), each beside its hip
    (the hip flexion joints' lateral offset of the URDF).
    """

    def __init__(self, ride: Ride) -> None:
        rider = ride.rider
        crank = rider.crank
        self._r = float(crank[C_R])
        self._arm0 = math.atan2(-crank[C_E0Z], crank[C_E0X])
        self._gravity = (float(crank[C_GX]), float(crank[C_GZ]))
        # The pelvis frame's pitch from upright (rad, about y): gravity is (0, 0, -g) in
        # the upright frame, (g sin b, 0, -g cos b) in the pelvis frame.
        self._upright = math.atan2(self._gravity[0], -self._gravity[1])
        self.crank_translation = (float(crank[C_CX]), 0.0, float(crank[C_CZ]))
        tf = JointTransforms(rider.body.anthropometry)
        lateral = {side: float(tf.translations_m[JOINT_NAMES.index(f'{side}_hip_flexion')][1])
                   for side in PEDAL_FRAMES}
        self.pedals = tuple((PEDAL_FRAMES[side], (sign * self._r, lateral[side], 0.0))
                            for side, sign in (('right', 1.0), ('left', -1.0)))

    def crank_rotation(self, theta: float) -> tuple[float, float, float, float]:
        """Return the crank frame's rotation in the pelvis frame at theta (rad): x y z w."""
        half = 0.5 * (theta + self._arm0)
        return (0.0, math.sin(half), 0.0, math.cos(half))

    def pedal_imu(self, theta: float, omega: float, alpha: float
                  ) -> tuple[float, float, float, float, float, float, float, float, float, float]:
        """Return what an IMU in the right pedal's frame reads: orientation, rate, force.

        theta (rad), omega (rad/s), alpha (rad/s^2): the crank. Returns the
        quaternion (x y z w) of the pedal frame in an upright frame (the pelvis
        frame turned back by the recline: z against gravity, x forward, as an
        IMU's attitude filter reports it), the angular velocity in the pedal
        frame (rad/s: omega about y) and the specific force an accelerometer
        there measures, a - g, in the pedal frame (m/s^2): the centripetal
        -omega^2 r along the arm, the tangential -alpha r along z (the arm
        turns about +y), less gravity (1 g upward at rest).
        """
        phi = theta + self._arm0
        c, s = math.cos(phi), math.sin(phi)
        gx, gz = self._gravity
        r = self._r
        fx = -omega * omega * r - (c * gx - s * gz)
        fz = -alpha * r - (s * gx + c * gz)
        half = 0.5 * (phi + self._upright)
        return (0.0, math.sin(half), 0.0, math.cos(half), 0.0, omega, 0.0, fx, 0.0, fz)


class RideMuscleCoupling(PathCoupling):
    """The muscle side of a ride: the paths on the rider's body, the muscles relaxed at theta_0.

    The muscles step as on any path body (:class:`PathCoupling`'s muscle
    side); they start relaxed at the ride's start posture, as the engine's
    (:class:`fes_sim.sim.cycling.Ride`). No body side: the crank is the body
    node's (:class:`RideBodyCore`).
    """

    def __init__(self, scenario: Scenario, ride: 'Ride | None' = None) -> None:
        ride = ride if ride is not None else Ride(scenario)
        body = ride.rider.body
        super().__init__(scenario, body, BodyPaths(scenario.geometry, body))
        self.ride = ride

    def new_muscles(self, names: 'Sequence[str] | None' = None) -> MuscleSet:
        """Relaxed muscles (all of the scenario's, or ``names``) at the ride's start."""
        names = list(self.scenario.muscle_names if names is None else names)
        rows = [self.scenario.muscle_names.index(n) for n in names]
        return MuscleSet(names, [self.scenario.muscle_params[r] for r in rows],
                         eps=self.ride.start_eps[rows])


def ride_muscle_coupling(scenario: Scenario) -> RideMuscleCoupling:
    """Return the muscle nodes' coupling of a ride (:class:`RideMuscleCoupling`)."""
    return RideMuscleCoupling(scenario)


class RideStimulatorCore:
    """The internal stimulator of a ride: timed settings and crank-angle windows, every step.

    Step k's output (stamped t_k) needs the crank angle and speed of the joint
    state stamped t_k (:meth:`put_crank`); it holds every muscle's setting
    (all channels, every step: the muscles wait for it at every step).
    ``output`` is None until the crank of t_0 is in.
    """

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.time = StepTime(scenario.step_s)
        ride = Ride(scenario)
        self.names = tuple(scenario.muscle_names)
        self._pattern = ride.pattern
        self._lead = scenario.crank_pattern.lead_s
        self._events = event_arrays(ride.schedule, scenario.step_s, self.names)
        n = len(self.names)
        self.pulse_width, self.intensity, self.frequency = np.zeros(n), np.zeros(n), np.zeros(n)
        # Compiled code loads now, not in the run's first step.
        ride_stimulation_step(0, ride.theta, ride.omega, self._lead, *self._pattern,
                              *self._events, 0, np.zeros(n), np.zeros(n), np.zeros(n))
        self.reset()

    def reset(self) -> None:
        """Back to t_0: nothing held, no crank state in."""
        self.k = 0
        self.pulse_width[:] = 0.0
        self.intensity[:] = 0.0
        self.frequency[:] = 0.0
        self._ev_next = 0
        self._crank: dict[int, tuple[float, float]] = {}
        self.output: 'StimulationOutput | None' = None

    def put_crank(self, k: int, theta: float, omega: float) -> bool:
        """Take the crank angle (rad) and speed (rad/s) stamped t_k.

        Returns True when this made the output of t_0 (the first crank of a run).
        """
        if k == 0:
            if self.k == 0 and self.output is None:
                self._crank[0] = (theta, omega)
                self._take(0)
                return True
            return False
        if k > self.k:
            self._crank[k] = (theta, omega)
        return False

    def _take(self, k: int) -> None:
        theta, omega = self._crank.pop(k)
        self._ev_next = ride_stimulation_step(k, theta, omega, self._lead, *self._pattern,
                                              *self._events, self._ev_next, self.pulse_width,
                                              self.intensity, self.frequency)
        self.output = StimulationOutput(self.names, tuple(self.pulse_width.tolist()),
                                        tuple(self.intensity.tolist()),
                                        tuple(self.frequency.tolist()))

    def ready_to_start(self) -> bool:
        """Whether the output of t_0 is made (the crank of t_0 is in)."""
        return self.output is not None

    def ready(self) -> bool:
        """Whether the crank of the next step is in."""
        return self.k + 1 in self._crank

    def missing_inputs(self) -> list[str]:
        """List the crank state the next output waits for, in words."""
        k = self.k + 1 if self.output is not None else 0
        return [] if k in self._crank else [f'joint state (crank) stamped t = '
                                            f'{self.time.t(k):.6g} s']

    def advance(self) -> None:
        """Step k -> k + 1: the settings held over step k + 1 (call when :meth:`ready`)."""
        self.k += 1
        self._take(self.k)


class RideBodyCore(BodyCore):
    """The body node's state in a ride: the crank, the rider's joints, the ride's signals.

    As :class:`BodyCore` (the muscle forces buffered by stamp and sender), but
    the step is the ride's (:func:`fes_sim.sim.cycling.ride_body_side_joints`):
    ``joint_state`` (3, 37) holds the 36 joints and the crank
    (:data:`RIDE_JOINT_NAMES`). ``ride_signals()``: the ride's signals at t_k.
    """

    def __init__(self, scenario: Scenario) -> None:
        if scenario.cycling is None:
            raise ValueError('ride body: the scenario has no cycling block')
        self.scenario = scenario
        self.ride = Ride(scenario)
        rider = self.ride.rider
        self.rider = rider
        self.body = rider.body
        self.time = StepTime(scenario.step_s)
        self.n_muscles = len(scenario.muscle_names)
        self._row = {n: i for i, n in enumerate(scenario.muscle_names)}
        self._rows_of: dict[str, tuple[tuple[str, ...], np.ndarray]] = {}
        self.joint_state = np.zeros((3, len(RIDE_JOINT_NAMES)))
        self.muscle_crank = np.zeros(self.n_muscles)
        self._step_forces = np.empty(self.n_muscles)
        self._ride_out = np.zeros(N_RO)
        self.frames = RideFrames(self.ride)
        self._distance_per_rad = scenario.cycling.load.distance_per_rad_m
        self._isokinetic = self.ride.isokinetic
        self._substeps = self.body.config.substeps
        self._terms = (*self.ride.path_terms, rider.legs, rider.crank, rider.posture,
                       rider.rider_columns, self.ride.held)
        self.warm_up(np.zeros_like(self.joint_state))
        self.reset()

    @property
    def q(self) -> np.ndarray:
        """The body's free joints at t_k (rad, its free joints' order), for /tf."""
        return self.joint_state[0, self.body.free_joint_index]

    def contact_wrenches(self) -> np.ndarray:
        """No floor under a rider: zeros (2, 6)."""
        return np.zeros((2, 6))

    def _step(self, k: int, crank_state: np.ndarray, forces: np.ndarray, works: np.ndarray,
              positive: np.ndarray, negative: np.ndarray, arms: np.ndarray,
              joints: np.ndarray, muscle_crank: np.ndarray, ride_out: np.ndarray) -> int:
        return ride_body_side_joints(self._isokinetic, k, self.time.dt, self._substeps,
                                     crank_state, forces, *self._terms, works, positive,
                                     negative, arms, joints, muscle_crank, ride_out)

    def warm_up(self, joint_state: np.ndarray) -> None:
        """Make a scratch step writing into ``joint_state`` (3, 37): compiled code loads now."""
        n_m = self.n_muscles
        ride = self.ride
        self._step(0, np.array([ride.theta, ride.omega, ride.theta]), ride.muscles.force.copy(),
                   np.zeros(4), np.zeros(n_m), np.zeros(n_m), np.zeros((n_m, len(JOINT_NAMES))),
                   joint_state, np.zeros(n_m), np.zeros(N_RO))

    def reset(self) -> None:
        """Back to t_0: the crank at its start, the relaxed muscles' torques, nothing buffered."""
        ride = self.ride
        n_m = self.n_muscles
        self._crank = np.array([ride.theta, ride.omega, ride.theta])
        self._works = np.zeros(4)
        self._positive, self._negative = np.zeros(n_m), np.zeros(n_m)
        self._arms = np.zeros((n_m, len(JOINT_NAMES)))
        start = ride.start_outputs()
        body = self.body
        js = self.joint_state
        js[0, :CRANK_COLUMN] = body.joint_positions(body.initial_state()[0])
        js[1, :CRANK_COLUMN] = 0.0
        js[2, :CRANK_COLUMN] = 0.0
        js[0, body.free_joint_index] = start.q
        js[1, body.free_joint_index] = start.v
        js[2, body.free_joint_index] = start.tau_free
        js[2, body.held_joint_index] = start.tau_held
        js[:, CRANK_COLUMN] = (ride.theta, ride.omega, start.tau_crank)
        self.muscle_crank[:] = start.muscle_crank
        self._ride_out[:] = (start.tau_crank, start.power_w, start.load_torque)
        self.k = 0
        self._alpha = 0.0
        self._forces: dict[str, dict[int, tuple[np.ndarray, np.ndarray]]] = {}

    def pedal_imu(self) -> tuple[float, ...]:
        """Return the right pedal's IMU at t_k (:meth:`RideFrames.pedal_imu`).

        The angular acceleration is the crank's mean over the step ending at
        t_k, (omega_k - omega_k-1) / dt (0 at t_0).
        """
        js = self.joint_state
        return self.frames.pedal_imu(float(js[0, CRANK_COLUMN]), float(js[1, CRANK_COLUMN]),
                                     self._alpha)

    def bind_joint_state(self, dst: np.ndarray) -> None:
        """Keep the joint state at t_k in ``dst`` (3, 37) from now on (a view of the message)."""
        dst[:] = self.joint_state
        self.joint_state = dst

    def ride_signals(self) -> dict[str, float]:
        """Return the ride's signals at t_k (over the step ending there).

        crank_angle (rad), cadence (rpm), muscle_torque and load_torque (N m),
        power (W), distance (m); as :class:`fes_sim.sim.cycling.RideResult`'s.
        """
        theta = float(self.joint_state[0, CRANK_COLUMN])
        omega = float(self.joint_state[1, CRANK_COLUMN])
        out = self._ride_out
        return {'crank_angle': theta, 'cadence': omega * _RPM_PER_RAD_S,
                'muscle_torque': float(out[RO_TAU_MUSCLE]), 'load_torque': float(out[RO_TAU_LOAD]),
                'power': float(out[RO_POWER_MUSCLE]),
                'distance': (theta - self.ride.theta) * self._distance_per_rad}

    def advance(self) -> None:
        """Step k -> k + 1 (call when :meth:`ready`): the ride's crank step."""
        k = self.k
        forces = self._take_forces()
        omega = float(self._crank[1])
        status = self._step(k, self._crank, forces, self._works, self._positive,
                            self._negative, self._arms, self.joint_state, self.muscle_crank,
                            self._ride_out)
        if status == 2:
            raise ValueError(f'ride body: the muscle paths failed at the joint state of '
                             f't = {self.time.t(k):.6g} s')
        if status != 0:
            raise ValueError(f'ride body: the crank step failed at t = {self.time.t(k):.6g} s '
                             f'(theta {self._crank[0]:g} rad, omega {self._crank[1]:g} rad/s: '
                             'not finite or a leg out of reach)')
        self._alpha = (float(self._crank[1]) - omega) / self.time.dt
        self.k = k + 1
