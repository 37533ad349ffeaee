"""Rotations, in the conventions of :mod:`specfuse.core.conventions`, written once and used everywhere.

Quaternions are scalar-first ``(w, x, y, z)`` and rotate body vectors into the world (``R_WB``);
Euler angles are ZYX, ``R = Rz(yaw) Ry(pitch) Rx(roll)``. Each rotation's matrix elements are one
expression (:func:`quat_elements`, :func:`euler_elements`) evaluated either on plain floats, where
the 50 Hz loop needs scalar speed, or on arrays, where many poses are handled at once: the same
formula, so the same numbers either way.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

__all__ = [
    "euler_elements", "euler_to_matrix", "matrix_to_euler", "matrix_to_quat", "quat_between", "quat_elements", "quat_from_yaw", "quat_multiply", "quat_rate_elements",
    "quat_to_matrix", "rotate_by_euler", "euler_rotation",
]  # fmt: skip

Elements = tuple  # nine matrix elements, row-major: r00, r01, r02, r10, ..., r22


def quat_elements(w, x, y, z) -> Elements:
    """The nine elements (row-major) of ``R_WB`` for a unit quaternion, on floats or on arrays."""
    return (
        1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y),
        2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x),
        2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y),
    )  # fmt: skip


def quat_rate_elements(w, x, y, z, p, q, r) -> tuple:
    """``dq/dt = q (x) (0, omega) / 2`` for the body rate ``(p, q, r)`` (FLU), on floats, arrays or symbols."""
    return (-0.5 * (x * p + y * q + z * r), 0.5 * (w * p + y * r - z * q),
            0.5 * (w * q + z * p - x * r), 0.5 * (w * r + x * q - y * p))  # fmt: skip


def quat_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The shortest rotation (4,) taking the unit vector ``a`` (3,) onto the unit vector ``b`` (not antiparallel)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    q = np.concatenate([[1.0 + float(a @ b)], np.cross(a, b)])
    return q / np.linalg.norm(q)


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The Hamilton product ``a b`` of two quaternions (4,): the rotation ``b``, then ``a``."""
    aw, ax, ay, az = np.asarray(a, dtype=float).tolist()
    bw, bx, by, bz = np.asarray(b, dtype=float).tolist()
    return np.array([aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw])  # fmt: skip


def quat_to_matrix(quaternion: np.ndarray) -> np.ndarray:
    """``R_WB`` of unit quaternions ``(..., 4)`` as ``(..., 3, 3)`` (one quaternion: a (3, 3) matrix)."""
    q = np.asarray(quaternion, dtype=float)
    if q.ndim == 1:
        e = quat_elements(*q.tolist())
        return np.array([e[0:3], e[3:6], e[6:9]])
    e = quat_elements(q[..., 0], q[..., 1], q[..., 2], q[..., 3])
    return np.stack(e, axis=-1).reshape(q.shape[:-1] + (3, 3))


def quat_from_yaw(yaw_rad: float) -> np.ndarray:
    """The level attitude ``(4,)`` heading ``yaw_rad`` (rad, counter-clockwise from east)."""
    return np.array([math.cos(0.5 * yaw_rad), 0.0, 0.0, math.sin(0.5 * yaw_rad)])


def matrix_to_quat(rotation: np.ndarray) -> np.ndarray:
    """Unit quaternions ``(..., 4)``, ``w >= 0``, of rotation matrices ``(..., 3, 3)`` (Shepperd's method).

    Of the four algebraically equal formulas it takes the one whose divisor is largest, so every
    rotation, including half turns, is converted to full precision.
    """
    rot = np.asarray(rotation, float)
    if rot.shape == (3, 3) and np.isfinite(rot).all():  # one matrix (a control cycle's): plain floats
        r = rot.tolist()
        diagonal = [r[0][0] + r[1][1] + r[2][2], r[0][0], r[1][1], r[2][2]]
        q = _shepperd(diagonal.index(max(diagonal)), r, math.sqrt, max)  # the first of equal largest, as argmax
        return np.array(q) * (-1.0 if q[0] < 0.0 else 1.0)
    r = rot.reshape(-1, 3, 3)
    elements = [[r[:, i, j] for j in range(3)] for i in range(3)]
    case = np.argmax(np.stack([r[:, 0, 0] + r[:, 1, 1] + r[:, 2, 2], r[:, 0, 0], r[:, 1, 1], r[:, 2, 2]], axis=1), axis=1)
    q = np.empty((r.shape[0], 4))
    with np.errstate(invalid="ignore", divide="ignore"):
        for i in range(4):
            q[case == i] = np.stack(_shepperd(i, elements, np.sqrt, np.maximum), 1)[case == i]
    q *= np.where(q[:, :1] < 0.0, -1.0, 1.0)
    return q.reshape(rot.shape[:-2] + (4,))


def _shepperd(case: int, r, sqrt, maximum) -> list:
    """Shepperd's formula ``case`` (0: from the trace, 1-3: from that diagonal element) for ``(w, x, y, z)``,
    from the elements ``r[i][j]`` as floats (with ``math.sqrt``, ``max``) or arrays (``np.sqrt``, ``np.maximum``)."""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = r
    if case == 0:
        s = 2.0 * sqrt(maximum(1.0 + (r00 + r11 + r22), 0.0))
        return [0.25 * s, (r21 - r12) / s, (r02 - r20) / s, (r10 - r01) / s]
    if case == 1:
        s = 2.0 * sqrt(maximum(1.0 + r00 - r11 - r22, 0.0))
        return [(r21 - r12) / s, 0.25 * s, (r01 + r10) / s, (r02 + r20) / s]
    if case == 2:
        s = 2.0 * sqrt(maximum(1.0 + r11 - r00 - r22, 0.0))
        return [(r02 - r20) / s, (r01 + r10) / s, 0.25 * s, (r12 + r21) / s]
    s = 2.0 * sqrt(maximum(1.0 + r22 - r00 - r11, 0.0))
    return [(r10 - r01) / s, (r02 + r20) / s, (r12 + r21) / s, 0.25 * s]


def euler_elements(cr, sr, cp, sp, cy, sy) -> Elements:
    """The nine elements (row-major) of ``Rz(yaw) Ry(pitch) Rx(roll)`` from the angles' cosines and sines."""
    return (
        cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr,
        sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr,
        -sp, cp * sr, cp * cr,
    )  # fmt: skip


def euler_to_matrix(roll: np.ndarray, pitch: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """ZYX Euler angles (broadcast together) to ``R = Rz(yaw) Ry(pitch) Rx(roll)``, shape ``(..., 3, 3)``."""
    cr, sr = np.cos(roll), np.sin(roll)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cy, sy = np.cos(yaw), np.sin(yaw)
    out = np.empty(np.broadcast(cr, cp, cy).shape + (3, 3))
    e = euler_elements(cr, sr, cp, sp, cy, sy)
    out[..., 0, 0], out[..., 0, 1], out[..., 0, 2] = e[0:3]
    out[..., 1, 0], out[..., 1, 1], out[..., 1, 2] = e[3:6]
    out[..., 2, 0], out[..., 2, 1], out[..., 2, 2] = e[6:9]
    return out


def matrix_to_euler(rotation: np.ndarray) -> np.ndarray:
    """ZYX Euler angles ``(..., 3)`` (roll, pitch, yaw; rad) of rotation matrices ``(..., 3, 3)``, the inverse of
    :func:`euler_to_matrix` for pitch within (-pi/2, pi/2)."""
    r = np.asarray(rotation, dtype=float)
    roll = np.arctan2(r[..., 2, 1], r[..., 2, 2])
    pitch = -np.arcsin(np.clip(r[..., 2, 0], -1.0, 1.0))
    yaw = np.arctan2(r[..., 1, 0], r[..., 0, 0])
    return np.stack([roll, pitch, yaw], axis=-1)


def euler_rotation(attitude: list[float]) -> Callable[[list[float]], list[float]]:
    """``v -> R(roll, pitch, yaw) @ v`` for one attitude, as plain floats (NaN where the attitude is not
    finite): the angles' trigonometry once for any number of vectors."""
    if not all(map(math.isfinite, attitude)):
        return lambda vector: [math.nan, math.nan, math.nan]
    roll, pitch, yaw = attitude
    e = euler_elements(math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch), math.cos(yaw), math.sin(yaw))

    def rotate(vector: list[float]) -> list[float]:
        x, y, z = vector
        return [e[0] * x + e[1] * y + e[2] * z, e[3] * x + e[4] * y + e[5] * z, e[6] * x + e[7] * y + e[8] * z]

    return rotate


def rotate_by_euler(attitude: list[float], vector: list[float]) -> list[float]:
    """``R(roll, pitch, yaw) @ v`` for one attitude, as plain floats (NaN where the attitude is not finite)."""
    return euler_rotation(attitude)(vector)
