"""The rotations every module shares: the conventions' signs, exact inverses, and scalar and array paths that agree."""

import math

import numpy as np
import pytest

from specfuse.core.geometry import (
    euler_elements,
    euler_to_matrix,
    matrix_to_quat,
    quat_elements,
    quat_from_yaw,
    quat_to_matrix,
    rotate_by_euler,
)


def _elementary(axis: int, a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    m = np.eye(3)
    m[i, i], m[i, j], m[j, i], m[j, j] = c, -s, s, c
    return m


def _random_quats(n: int, seed: int = 0) -> np.ndarray:
    q = np.random.default_rng(seed).normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def test_euler_is_zyx_with_flu_signs_and_broadcasts_a_scalar_heading():
    """R = Rz(yaw) Ry(pitch) Rx(roll) (conventions.py); roll lowers starboard, pitch the bow, yaw turns it to port."""
    rng = np.random.default_rng(3)
    roll, pitch = rng.uniform(-0.5, 0.5, (2, 7))
    rot = euler_to_matrix(roll, pitch, 1.2)
    assert rot.shape == (7, 3, 3) and euler_to_matrix(0.1, 0.2, 0.3).shape == (3, 3)
    for k in range(7):
        expected = _elementary(2, 1.2) @ _elementary(1, pitch[k]) @ _elementary(0, roll[k])
        np.testing.assert_allclose(rot[k], expected, atol=1e-15)
    r = euler_to_matrix(np.array([0.2, 0.0, 0.0]), np.array([0.0, 0.2, 0.0]), np.array([0.0, 0.0, 0.2]))
    assert (r[0] @ [0.0, -1.0, 0.0])[2] < 0 and (r[1] @ [1.0, 0.0, 0.0])[2] < 0 and (r[2] @ [1.0, 0.0, 0.0])[1] > 0


def test_quaternions_rotate_body_into_world_and_invert_exactly():
    q = _random_quats(200)
    rot = quat_to_matrix(q)
    np.testing.assert_allclose(np.einsum("nji,njk->nik", rot, rot), np.broadcast_to(np.eye(3), rot.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(rot), 1.0, atol=1e-12)
    back = matrix_to_quat(rot)
    np.testing.assert_allclose(back, q * np.sign(q[:, :1]), atol=1e-12)  # the same rotation, w >= 0
    half_turns = np.array([[0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]])
    np.testing.assert_allclose(np.abs(matrix_to_quat(quat_to_matrix(half_turns))), half_turns, atol=1e-15)
    nose = quat_to_matrix(quat_from_yaw(math.pi / 2)) @ [1.0, 0.0, 0.0]
    np.testing.assert_allclose(nose, [0.0, 1.0, 0.0], atol=1e-15)  # heading from east, counter-clockwise


@pytest.mark.parametrize("seed", range(3))
def test_the_scalar_and_array_paths_give_the_same_bits(seed):
    q = _random_quats(5, seed)
    stacked = quat_to_matrix(q)
    for k in range(5):
        assert np.array_equal(quat_to_matrix(q[k]), stacked[k])
        assert np.array_equal(np.array(quat_elements(*q[k].tolist())).reshape(3, 3), stacked[k])
    angles = np.random.default_rng(seed).uniform(-1.0, 1.0, (5, 3))
    rot = euler_to_matrix(angles[:, 0], angles[:, 1], angles[:, 2])
    v = [0.3, -1.2, 0.45]
    for k in range(5):
        assert np.array_equal(np.array(rotate_by_euler(angles[k].tolist(), v)), np.array(
            [sum(a * b for a, b in zip(row, v)) for row in rot[k].tolist()]))  # fmt: skip
        c = [math.cos(a) for a in angles[k]]
        s = [math.sin(a) for a in angles[k]]
        assert np.array_equal(np.array(euler_elements(c[0], s[0], c[1], s[1], c[2], s[2])).reshape(3, 3), rot[k])
    assert all(math.isnan(x) for x in rotate_by_euler([math.nan, 0.0, 0.0], v))
    # one matrix goes through plain floats: the same bits as the batch, whichever of Shepperd's four cases
    # (the half turns and a turn about each axis by more than 90 deg pick cases 1-3)
    cases = np.vstack([_random_quats(200, seed), np.eye(4), [[0.3, 0.95, 0.0, 0.0], [0.3, 0.0, 0.95, 0.0], [0.3, 0.0, 0.0, 0.95]]])
    batch = quat_to_matrix(cases / np.linalg.norm(cases, axis=1, keepdims=True))
    together = matrix_to_quat(batch)
    assert all(np.array_equal(matrix_to_quat(batch[k]), together[k]) for k in range(len(batch)))
    nan_matrix = np.eye(3)
    nan_matrix[0, 1] = math.nan
    assert np.array_equal(matrix_to_quat(nan_matrix), matrix_to_quat(nan_matrix[None])[0], equal_nan=True)


def test_matrix_to_euler_inverts_euler_to_matrix():
    from specfuse.core.geometry import euler_to_matrix, matrix_to_euler

    rng = np.random.default_rng(4)
    angles = np.column_stack([rng.uniform(-np.pi, np.pi, 200), rng.uniform(-1.5, 1.5, 200), rng.uniform(-np.pi, np.pi, 200)])
    back = matrix_to_euler(euler_to_matrix(angles[:, 0], angles[:, 1], angles[:, 2]))
    assert np.allclose(back, angles, atol=1e-12)
