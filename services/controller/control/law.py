"""The 4-channel bilateral law and the other acceleration references, as pure functions.

Leader ``l`` and follower ``f``; angles rad, velocities rad/s, reaction torques N*m (gripper: m,
m/s, N); every array ``(5,)`` (or broadcastable), gains from
:class:`services.controller.control.config.GainConfig`. The law makes the differential mode a
position servo (``theta_l - theta_f -> 0``) and the common mode a force servo
(``tau_l + tau_f -> 0``):

    acc_f =  Kp (theta_l - theta_f) + Kd (v_l - v_f) - Kf (tau_l + tau_f)
    acc_l = -Kp (theta_l - theta_f) - Kd (v_l - v_f) - Kf (tau_l + tau_f)

The acceleration reference becomes a current through the DOB:
``i_ref = (J_n * acc_ref + tau_dis) / K_t``.
"""

from __future__ import annotations

from services.controller.control.filters import FloatArray


def bilateral_acceleration(
    theta_l: FloatArray,
    vel_l: FloatArray,
    tau_l: FloatArray,
    theta_f: FloatArray,
    vel_f: FloatArray,
    tau_f: FloatArray,
    gains: tuple[FloatArray, FloatArray, FloatArray],
) -> tuple[FloatArray, FloatArray]:
    """Return ``(acc_l, acc_f)``, rad/s^2, for gains ``(Kp, Kd, Kf)``."""
    position, force = _position_force(theta_l, vel_l, tau_l, theta_f, vel_f, tau_f, gains)
    return -position - force, position - force


def follower_acceleration(
    theta_l: FloatArray,
    vel_l: FloatArray,
    tau_l: FloatArray,
    theta_f: FloatArray,
    vel_f: FloatArray,
    tau_f: FloatArray,
    gains: tuple[FloatArray, FloatArray, FloatArray],
) -> FloatArray:
    """``acc_f`` of :func:`bilateral_acceleration` alone, rad/s^2 (where ``acc_l`` is not
    used: the autonomous leader servoes to its reference instead)."""
    position, force = _position_force(theta_l, vel_l, tau_l, theta_f, vel_f, tau_f, gains)
    return position - force


def _position_force(
    theta_l: FloatArray,
    vel_l: FloatArray,
    tau_l: FloatArray,
    theta_f: FloatArray,
    vel_f: FloatArray,
    tau_f: FloatArray,
    gains: tuple[FloatArray, FloatArray, FloatArray],
) -> tuple[FloatArray, FloatArray]:
    """The differential (position) and common (force) terms of the law."""
    kp, kd, kf = gains
    position = kp * (theta_l - theta_f) + kd * (vel_l - vel_f)
    force = kf * (tau_l + tau_f)
    return position, force


def servo_acceleration(
    target: FloatArray,
    target_vel: FloatArray,
    theta: FloatArray,
    vel: FloatArray,
    kp: FloatArray,
    kd: FloatArray,
) -> FloatArray:
    """PD acceleration toward ``target`` (rad, rad/s): ``kp * e + kd * de``, rad/s^2."""
    return kp * (target - theta) + kd * (target_vel - vel)


def damping_acceleration(vel: FloatArray, kd: FloatArray) -> FloatArray:
    """Brake-like stop ``-kd * vel``, rad/s^2 (used in ``fault``)."""
    return -kd * vel


def current_reference(
    acc: FloatArray, disturbance: FloatArray, inertia: FloatArray, torque_constant: FloatArray
) -> FloatArray:
    """Acceleration control through the DOB: ``(J_n * acc + tau_dis) / K_t``, A (unsaturated)."""
    return (inertia * acc + disturbance) / torque_constant
