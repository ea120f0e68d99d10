"""The rider on the crank: one degree of freedom, the crank angle, and its exact equation.

Both legs close a planar chain with the crank (:mod:`fes_sim.body.cycling.legs`):
the four joint angles q = (right hip, right knee, left hip, left knee) are
functions of the crank angle theta alone, q = Phi(theta) (the left leg at
theta + pi). With q' = dPhi/dtheta and q'' = d2Phi/dtheta2 (exact, closed
form), dq/dt = q' omega and d2q/dt2 = q' domega/dt + q'' omega^2, so the
legs' equation M(q) d2q/dt2 + h(q, dq/dt) = tau + (pedal reactions),
projected on q' (the pedal reactions do no work along the crank's own
motion), and the crank's load give the crank's equation:

    (q'^T M q' + I_load) domega/dt = q'^T (tau + tau_passive - h - M q'' omega^2) + tau_load

tau the muscle torques on the four joints (N m, held over an exchange step),
tau_passive the joints' passive moments (damping, knee ligaments,
Riener-Edrich; :mod:`fes_sim.body.passive`), tau_load the load's
(:mod:`fes_sim.body.cycling.load`). :func:`crank_step` advances (theta,
omega) by classical RK4 and integrates the load's and the passive moments'
work alongside; the muscles' work over a step is exactly tau . (q(theta_k+1)
- q(theta_k)), because tau is held in joint space. Kinetic energy 1/2 omega^2
(q'^T M q' + I_load), potential energy that of the legs (zero at the pelvis
origin): the tests check that the muscles', load's and passive work equal
the change of their sum.

:class:`Rider` builds it once from a :class:`CyclingConfig` and the body's
keys: the Pinocchio model of the Human 36 body with the hips' flexion and
the knees free, every other joint held (the ankles at the set angle), the
legs' planar parameters read from it, the crank's packed parameters, and
the reach check.
"""

from dataclasses import replace
import math
from typing import Optional

from numba import njit
import numpy as np

from fes_sim.body.anthropometry import Anthropometry
from fes_sim.body.cycling.config import CyclingConfig
from fes_sim.body.cycling.legs import (K_DDQH, K_DDQK, K_DQH, K_DQK, K_QH, K_QK, L_HX, L_HZ,
                                       leg_kinematics, leg_lengths, leg_mass_bias,
                                       leg_parameters, leg_potential_energy, N_KIN,
                                       RIDER_JOINTS, SIDES)
from fes_sim.body.dynamics import Body, BodyConfig, Integrator, Posture
from fes_sim.body.passive import andersen_knee_ligament_moment, riener_edrich_knee_moment
from fes_sim.body.urdf import JOINT_NAMES

# Columns of the crank's parameter vector (Rider.crank).
(C_CX, C_CZ, C_R, C_E0X, C_E0Z, C_GX, C_GZ, C_INERTIA, C_T0, C_B, C_C2, C_W_SMOOTH, C_DAMP,
 C_LIGAMENT, C_RIENER, C_RIENER_C, C_ANKLE, C_ISO_OMEGA) = range(18)
N_CRANK = 18

# The leg is refused when its knee, at the pedal farthest from the hip, comes closer to
# straight than this (rad): near a straight knee dq/dtheta grows without bound [chosen:
# 5 deg]. And when the knee flexes past the URDF's nominal range at the nearest point.
MIN_KNEE_BEND_RAD = 5.0 * math.pi / 180.0
MAX_KNEE_FLEXION_RAD = 140.0 * math.pi / 180.0
# The hip joints of the legs sit at one sagittal position; two hips this far apart
# (m) in x or z would need one crank each.
_SAME_HIP_TOL_M = 1e-9


@njit(cache=True, nogil=True, inline='always')
def pedal_of(theta, crank):
    """Pedal point on the crank circle at theta (x, z, dx, dz, ddx, ddz): pelvis frame, per rad.

    e(theta) = R(-theta) e0 (the crank turns about +y), P = C + r e,
    P' = -r S e = r (e_z, -e_x), P'' = -r e.
    """
    c, s = math.cos(theta), math.sin(theta)
    ex = crank[C_E0X] * c + crank[C_E0Z] * s
    ez = -crank[C_E0X] * s + crank[C_E0Z] * c
    r = crank[C_R]
    return (crank[C_CX] + r * ex, crank[C_CZ] + r * ez, r * ez, -r * ex, -r * ex, -r * ez)


@njit(cache=True, nogil=True)
def rider_kinematics(theta, legs, crank, kin):
    """Write both legs' kinematics (2, N_KIN) at crank angle theta (rad); 0 ok, 1 unreachable."""
    status = 0
    for side in range(2):
        px, pz, dpx, dpz, ddpx, ddpz = pedal_of(theta + side * math.pi, crank)
        status |= leg_kinematics(px, pz, dpx, dpz, ddpx, ddpz, legs[side], kin[side])
    return status


@njit(cache=True, nogil=True, inline='always')
def load_torque_compiled(omega, crank):
    """tau_load (N m) of :func:`fes_sim.body.cycling.load.load_torque`, from the packed crank."""
    return (-crank[C_T0] * math.tanh(omega / crank[C_W_SMOOTH]) - crank[C_B] * omega
            - crank[C_C2] * omega * abs(omega))


@njit(cache=True, nogil=True, inline='always')
def passive_moments(qh, qk, vh, vk, crank):
    """Passive moments (hip, knee) on one leg (N m): damping, knee ligament, Riener-Edrich."""
    tau_h = -crank[C_DAMP] * vh
    tau_k = -crank[C_DAMP] * vk
    if crank[C_LIGAMENT] != 0.0:
        tau_k += crank[C_LIGAMENT] * andersen_knee_ligament_moment(qk)
    if crank[C_RIENER] != 0.0:
        tau_k += riener_edrich_knee_moment(qh, qk, crank[C_ANKLE], crank[C_RIENER_C])
    return tau_h, tau_k


@njit(cache=True, nogil=True)
def crank_terms(theta, omega, tau, legs, crank, kin):
    """Evaluate the crank's equation at (theta, omega) under the joint torques tau (4,), N m.

    Returns (inertia kg m^2 = q'^T M q' + I_load, domega/dt rad/s^2, muscle
    crank torque q'^T tau, passive crank torque q'^T tau_passive, load torque,
    N m). ``kin`` (2, N_KIN): scratch, left holding the kinematics at theta.
    nan if a leg cannot reach its pedal.
    """
    if rider_kinematics(theta, legs, crank, kin) != 0:
        return math.nan, math.nan, math.nan, math.nan, math.nan
    inertia = crank[C_INERTIA]
    force = 0.0
    muscle = 0.0
    passive = 0.0
    for side in range(2):
        k = kin[side]
        qh, qk = k[K_QH], k[K_QK]
        dh, dk = k[K_DQH], k[K_DQK]
        vh, vk = dh * omega, dk * omega
        m00, m01, m11, h0, h1 = leg_mass_bias(qh, qk, vh, vk, legs[side], crank[C_GX],
                                              crank[C_GZ])
        ph, pk = passive_moments(qh, qk, vh, vk, crank)
        ah = k[K_DDQH] * omega * omega
        ak = k[K_DDQK] * omega * omega
        th = tau[2 * side]
        tk = tau[2 * side + 1]
        inertia += dh * (m00 * dh + m01 * dk) + dk * (m01 * dh + m11 * dk)
        force += (dh * (th + ph - h0 - m00 * ah - m01 * ak)
                  + dk * (tk + pk - h1 - m01 * ah - m11 * ak))
        muscle += dh * th + dk * tk
        passive += dh * ph + dk * pk
    load = load_torque_compiled(omega, crank)
    return inertia, (force + load) / inertia, muscle, passive, load


@njit(cache=True, nogil=True)
def crank_step(theta, omega, tau, legs, crank, dt, substeps, kin):
    """Advance the crank by dt (s) in ``substeps`` RK4 steps, tau (4,) N m held.

    Returns (theta, omega, load work J, passive work J, status): the works of
    the load's and the passive moments over the step, integrated with the
    state; status 0 ok, 1 not finite (a leg out of reach, a bad input).
    """
    h = dt / substeps
    w_load = 0.0
    w_passive = 0.0
    for _ in range(substeps):
        _, a1, _, p1, l1 = crank_terms(theta, omega, tau, legs, crank, kin)
        o2 = omega + 0.5 * h * a1
        _, a2, _, p2, l2 = crank_terms(theta + 0.5 * h * omega, o2, tau, legs, crank, kin)
        o3 = omega + 0.5 * h * a2
        _, a3, _, p3, l3 = crank_terms(theta + 0.5 * h * o2, o3, tau, legs, crank, kin)
        o4 = omega + h * a3
        _, a4, _, p4, l4 = crank_terms(theta + h * o3, o4, tau, legs, crank, kin)
        w_load += h / 6.0 * (l1 * omega + 2.0 * l2 * o2 + 2.0 * l3 * o3 + l4 * o4)
        w_passive += h / 6.0 * (p1 * omega + 2.0 * p2 * o2 + 2.0 * p3 * o3 + p4 * o4)
        theta = theta + h / 6.0 * (omega + 2.0 * o2 + 2.0 * o3 + o4)
        omega = omega + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
    ok = math.isfinite(theta) and math.isfinite(omega) and math.isfinite(w_load) \
        and math.isfinite(w_passive)
    return theta, omega, w_load, w_passive, 0 if ok else 1


@njit(cache=True, nogil=True)
def rider_energy(theta, omega, legs, crank, kin):
    """(kinetic, potential) energy (J) of legs and load at (theta, omega)."""
    inertia = crank[C_INERTIA]
    potential = 0.0
    rider_kinematics(theta, legs, crank, kin)
    for side in range(2):
        k = kin[side]
        qh, qk = k[K_QH], k[K_QK]
        dh, dk = k[K_DQH], k[K_DQK]
        m00, m01, m11, _, _ = leg_mass_bias(qh, qk, 0.0, 0.0, legs[side], crank[C_GX],
                                            crank[C_GZ])
        inertia += dh * (m00 * dh + m01 * dk) + dk * (m01 * dh + m11 * dk)
        potential += leg_potential_energy(qh, qk, legs[side], crank[C_GX], crank[C_GZ])
    return 0.5 * inertia * omega * omega, potential


@njit(cache=True, nogil=True)
def motor_torque(theta, omega, tau, legs, crank, kin):
    """Return the torque (N m) a motor applies to hold omega constant at theta (isokinetic).

    From the crank's equation with domega/dt = 0:
    -q'^T (tau + tau_passive - h - M q'' omega^2) - tau_load.
    """
    inertia, accel, _, _, _ = crank_terms(theta, omega, tau, legs, crank, kin)
    return -accel * inertia


def body_config_for_ride(config: CyclingConfig, body: BodyConfig) -> BodyConfig:
    """Return the body's keys for a ride: seated, hips' flexion and knees free, ankles held.

    The body's free joints are replaced (the scenario loader refuses a
    ``free_joints`` key). ValueError (naming the key) if the body sets what
    the ride decides: a free flyer, a seat, the ankles at another angle, or
    an integrator other than RK4.
    Applied to its own result, it returns it unchanged.
    """
    if body.free_flyer:
        raise ValueError('scenario.body.free_flyer: a rider sits on a fixed seat; '
                         'leave free_flyer out')
    if body.integrator != Integrator.RK4:
        raise ValueError('scenario.body.integrator: a ride integrates its crank with rk4 '
                         '(crank_step); leave integrator out')
    if body.passive.seat:
        raise ValueError('scenario.body.passive.seat: the crank holds the thighs; '
                         'leave seat out')
    for side in SIDES:
        name = f'{side}_ankle_dorsiflexion'
        if name in body.joint_angles_rad and body.joint_angles_rad[name] != config.ankle_rad:
            raise ValueError(f'scenario.body.joint_angles_rad.{name}: the ankles are held at '
                             f'cycling.ankle_angle_deg; set it there')
    angles = dict(body.joint_angles_rad)
    for side in SIDES:
        angles[f'{side}_ankle_dorsiflexion'] = config.ankle_rad
    return replace(body, posture=Posture.SEATED, free_joints=RIDER_JOINTS,
                   joint_angles_rad=angles, hinge_fast_path=False).validated()


class Rider:
    """The rider and the crank of a ride, built once (module docstring).

    Attributes: ``config``, ``body`` (the Pinocchio body, gravity turned
    into the pelvis frame), ``legs`` (2, N_LEG) the legs' planar parameters
    (right, left), ``crank`` (N_CRANK,) the crank's, ``rider_columns`` the
    four joints' columns in JOINT_NAMES (RIDER_JOINTS order), ``posture``
    (36,) rad every joint at the ride's held angles, ``free_slots`` the
    rider slot of each of the body's free joints (its order).
    """

    def __init__(self, config: CyclingConfig, body_config: Optional[BodyConfig] = None) -> None:
        cfg = body_config_for_ride(config, body_config if body_config is not None
                                   else BodyConfig())
        self.config = config
        self.body = Body(cfg)
        gx, gz = config.gravity_pelvis(cfg.gravity_m_s2)
        self.body.model.gravity.linear = np.array([gx, 0.0, gz])
        self.body.full_model.gravity.linear = np.array([gx, 0.0, gz])
        self.legs = np.stack([leg_parameters(self.body.model, self.body.full_model, side,
                                             config.ankle_rad, config.pedal_offset_m)
                              for side in SIDES])
        right, left = self.legs
        if abs(right[L_HX] - left[L_HX]) > _SAME_HIP_TOL_M or \
                abs(right[L_HZ] - left[L_HZ]) > _SAME_HIP_TOL_M:
            raise ValueError('rider: the hips are not at one sagittal position')
        check_reach(config, self.body.anthropometry)
        cx, cz = config.crank_centre_pelvis_m
        dx, dz = right[L_HX] - cx, right[L_HZ] - cz
        distance = math.hypot(dx, dz)
        crank = np.zeros(N_CRANK)
        crank[[C_CX, C_CZ, C_R]] = cx, cz, config.crank_length_m
        crank[C_E0X], crank[C_E0Z] = dx / distance, dz / distance
        crank[C_GX], crank[C_GZ] = gx, gz
        load = config.load
        crank[[C_INERTIA, C_T0, C_B, C_C2, C_W_SMOOTH]] = load.as_array()
        passive = cfg.passive
        crank[C_DAMP] = passive.damping_n_m_s_per_rad
        crank[C_LIGAMENT] = passive.knee_ligament_scale if passive.knee_ligament else 0.0
        crank[C_RIENER] = 1.0 if passive.riener_edrich else 0.0
        crank[C_RIENER_C] = passive.riener_edrich_c_per_deg
        crank[C_ANKLE] = config.ankle_rad
        crank[C_ISO_OMEGA] = load.isokinetic_rad_s
        self.crank = crank
        self.hip_to_crank_m = distance
        self.rider_columns = np.array([JOINT_NAMES.index(n) for n in RIDER_JOINTS],
                                      dtype=np.int64)
        self.posture = self.body.joint_positions(self.body.initial_state()[0])
        self.free_slots = np.array([RIDER_JOINTS.index(n) for n in self.body.free_joint_names],
                                   dtype=np.int64)
        self._kin = np.empty((2, N_KIN))

    # ---- Python access, for set-up, reports and tests ----
    def kinematics(self, theta: float) -> np.ndarray:
        """Both legs' (q_h, q_k, q_h', q_k', q_h'', q_k'') at theta (2, N_KIN); rad, per rad."""
        kin = np.empty((2, N_KIN))
        if rider_kinematics(float(theta), self.legs, self.crank, kin):
            raise ValueError(f'rider: a leg cannot reach its pedal at theta = {theta!r} rad')
        return kin

    def joint_state(self, theta: float, omega: float) -> tuple[np.ndarray, np.ndarray]:
        """All 36 joint angles (rad) and rates (rad/s) at crank angle theta and speed omega."""
        kin = self.kinematics(theta)
        position = self.posture.copy()
        velocity = np.zeros(len(JOINT_NAMES))
        for side in range(2):
            position[self.rider_columns[2 * side]] = kin[side, K_QH]
            position[self.rider_columns[2 * side + 1]] = kin[side, K_QK]
            velocity[self.rider_columns[2 * side]] = kin[side, K_DQH] * omega
            velocity[self.rider_columns[2 * side + 1]] = kin[side, K_DQK] * omega
        return position, velocity

    def rider_q(self, theta: float) -> np.ndarray:
        """Return the four rider joints' angles (RIDER_JOINTS order, rad) at theta."""
        kin = self.kinematics(theta)
        return np.array([kin[0, K_QH], kin[0, K_QK], kin[1, K_QH], kin[1, K_QK]])

    def body_q(self, theta: float, omega: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Return the body's (q, v) (its free joints' order) at theta, omega."""
        kin = self.kinematics(theta)
        q = np.array([kin[0, K_QH], kin[0, K_QK], kin[1, K_QH], kin[1, K_QK]])
        dq = np.array([kin[0, K_DQH], kin[0, K_DQK], kin[1, K_DQH], kin[1, K_DQK]])
        return q[self.free_slots], dq[self.free_slots] * omega

    def acceleration(self, theta: float, omega: float, tau: np.ndarray) -> float:
        """domega/dt (rad/s^2) under joint torques tau (4,), RIDER_JOINTS order, N m."""
        return float(crank_terms(float(theta), float(omega), np.asarray(tau, dtype=float),
                                 self.legs, self.crank, self._kin)[1])

    def energy(self, theta: float, omega: float) -> tuple[float, float]:
        """Return the kinetic and the potential energy, in J."""
        return rider_energy(float(theta), float(omega), self.legs, self.crank, self._kin)


def check_reach(config: CyclingConfig, anthropometry: Anthropometry) -> float:
    """Refuse a crank the legs cannot reach all round; return the hip to crank distance (m).

    From the segment table (:func:`fes_sim.body.cycling.legs.leg_lengths`,
    no Pinocchio), so the scenario loader refuses a bad geometry before
    anything runs, naming cycling's key (ValueError). The hip-pedal distance d
    runs from D - r to D + r over a turn (D hip to crank centre, r the
    crank): the knee's bend at D + r (the angle between the thigh and the
    knee-pedal line) must stay >= MIN_KNEE_BEND_RAD and the knee flexion at
    D - r <= MAX_KNEE_FLEXION_RAD; the crank circle must not reach the hip.
    """
    crank = config.crank_length_m
    cx, cz = config.crank_centre_pelvis_m
    distance = 0.0
    for side in SIDES:
        hx, hz, l1, g1, l2, g2 = leg_lengths(anthropometry, side, config.ankle_rad,
                                             config.pedal_offset_m)
        distance = math.hypot(hx - cx, hz - cz)
        if distance <= crank:
            raise ValueError(f'cycling.crank_centre_m: the crank circle (crank_length_m '
                             f'{crank} m) reaches the hip ({distance:.3f} m away); move the '
                             f'crank centre away')
        far, near = distance + crank, distance - crank
        reach = math.sqrt(l1 * l1 + l2 * l2 + 2.0 * l1 * l2 * math.cos(MIN_KNEE_BEND_RAD))
        if far > reach:
            raise ValueError(
                f'cycling.crank_centre_m: the {side} leg cannot reach the far pedal: hip to '
                f'pedal {far:.3f} m there (crank centre {distance:.3f} m from the hip + '
                f'crank_length_m {crank} m), the leg reaches {reach:.3f} m with the knee '
                f'{math.degrees(MIN_KNEE_BEND_RAD):g} deg from straight (thigh {l1:.3f} m, '
                f'knee to pedal {l2:.3f} m with pedal_offset_m); move the crank centre '
                f'closer')
        cos_e = (near * near - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
        knee = math.acos(max(-1.0, min(1.0, cos_e))) - g1 + g2
        if cos_e <= -1.0 or knee > MAX_KNEE_FLEXION_RAD:
            raise ValueError(
                f'cycling.crank_centre_m: the {side} knee would flex past '
                f'{math.degrees(MAX_KNEE_FLEXION_RAD):g} deg at the near pedal (hip to pedal '
                f'{near:.3f} m); move the crank centre away or shorten crank_length_m')
    return distance
