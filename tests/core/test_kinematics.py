"""IK kinematics: rotations, cable vectors, structure matrix and the analytic length Jacobian."""

import numpy as np
import pytest

from cdpr_gym.core import (
    CdprGeometry,
    cable_lengths,
    cable_vectors,
    euler_from_rotation,
    euler_rate_matrix,
    length_jacobian,
    rotation_xyz,
    structure_matrix,
    unit_vectors,
)
from tests.strategies import random_geometry, random_poses


def test_rotation_is_xyz_euler():
    a, b, c = 0.3, -0.2, 0.5
    Rx = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    Ry = np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])
    Rz = np.array([[np.cos(c), -np.sin(c), 0], [np.sin(c), np.cos(c), 0], [0, 0, 1]])
    np.testing.assert_allclose(rotation_xyz([a, b, c]), Rx @ Ry @ Rz, atol=1e-15)
    np.testing.assert_allclose(euler_from_rotation(Rx @ Ry @ Rz), [a, b, c], atol=1e-12)


def test_euler_rate_matrix_matches_finite_differences():
    rng = np.random.default_rng(1)
    for _ in range(20):
        th = rng.uniform(-1, 1, 3)
        E = euler_rate_matrix(th)
        R = rotation_xyz(th)
        for k in range(3):
            h = np.zeros(3)
            h[k] = 1e-7
            dR = (rotation_xyz(th + h) - rotation_xyz(th - h)) / 2e-7
            W = dR @ R.T  # [ω]× for a unit rate of angle k
            np.testing.assert_allclose([W[2, 1], W[0, 2], W[1, 0]], E[:, k], atol=1e-7)


def test_vectorised_shapes_and_values():
    g = CdprGeometry.default("left")
    q = random_poses(g, np.random.default_rng(0), 5)
    assert cable_vectors(g, q).shape == (5, 8, 3)
    assert cable_lengths(g, q).shape == (5, 8)
    assert structure_matrix(g, q).shape == (5, 6, 8)
    assert length_jacobian(g, q).shape == (5, 8, 6)
    for k in range(5):
        np.testing.assert_allclose(cable_lengths(g, q)[k], cable_lengths(g, q[k]))
        R = rotation_xyz(q[k, 3:])
        ab = q[k, :3] + g.attachments @ R.T - g.anchors
        np.testing.assert_allclose(cable_lengths(g, q[k]), np.linalg.norm(ab, axis=1))
    np.testing.assert_allclose(np.linalg.norm(unit_vectors(g, q), axis=-1), 1.0)


@pytest.mark.parametrize("seed", range(8))
def test_analytic_jacobian_matches_finite_differences(seed):
    rng = np.random.default_rng(seed)
    g = random_geometry(rng)
    for q in random_poses(g, rng, 10, max_angle_deg=30):
        J = length_jacobian(g, q)
        Jn = np.empty_like(J)
        for k in range(6):
            h = np.zeros(6)
            h[k] = 1e-6
            Jn[:, k] = (cable_lengths(g, q + h) - cable_lengths(g, q - h)) / 2e-6
        np.testing.assert_allclose(J, Jn, atol=1e-8)


def test_structure_matrix_is_minus_length_jacobian_transpose():
    g = CdprGeometry.default("right")
    q = random_poses(g, np.random.default_rng(3), 1)[0]
    W = structure_matrix(g, q)
    T = np.eye(6)
    T[3:, 3:] = euler_rate_matrix(q[3:])
    np.testing.assert_allclose(length_jacobian(g, q), -(W.T @ T), atol=1e-14)
    # cable wrench: forces pull toward the anchors; moments about the control point
    f = np.linspace(1, 8, 8)
    u = unit_vectors(g, q)
    rb = (rotation_xyz(q[3:]) @ g.attachments.T).T
    np.testing.assert_allclose(W @ f, np.concatenate([(f[:, None] * u).sum(0), np.cross(rb, f[:, None] * u).sum(0)]))


@pytest.mark.parametrize("seed", range(3))
def test_structure_matrix_batch_equals_single_pose(seed):
    """The batched numpy path and the scalar one-pose path agree row by row (forces and moments), and both
    match the definition column i = [u_i; (R·B_i) × u_i]."""
    rng = np.random.default_rng(seed)
    g = random_geometry(rng)
    q = random_poses(g, rng, 12, max_angle_deg=30)
    batch = structure_matrix(g, q.reshape(3, 4, 6))
    assert batch.shape == (3, 4, 6, 8)
    for k, pose in enumerate(q):
        single = structure_matrix(g, pose)
        rb = g.attachments @ rotation_xyz(pose[3:]).T
        u = g.anchors - pose[:3] - rb
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        np.testing.assert_allclose(single, np.vstack([u.T, np.cross(rb, u).T]), atol=1e-14)
        np.testing.assert_allclose(batch[k // 4, k % 4, :3], single[:3], atol=1e-14)
        np.testing.assert_allclose(batch[k // 4, k % 4, 3:], single[3:], atol=1e-14)
    np.testing.assert_allclose(length_jacobian(g, q), [length_jacobian(g, p) for p in q], atol=1e-14)
