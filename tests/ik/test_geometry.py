"""Rigid fits, quaternions and mirroring."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from bridge.ik.geometry import (
    MIRROR,
    matrix_to_quat_xyzw,
    mirror_quat_xyzw,
    quat_xyzw_to_matrix,
    rigid_fit,
)


def test_rigid_fit_recovers_a_transform():
    rng = np.random.default_rng(0)
    local = rng.normal(size=(6, 3))
    r = Rotation.random(random_state=2).as_matrix()
    world = local @ r.T + [1.0, -2.0, 0.5]
    r_fit, t_fit, spread = rigid_fit(local, world)
    np.testing.assert_allclose(r_fit, r, atol=1e-12)
    np.testing.assert_allclose(t_fit, [1.0, -2.0, 0.5], atol=1e-12)
    assert spread > 0.1


def test_rigid_fit_flags_collinear_points():
    line = np.outer(np.arange(4.0), [1.0, 2.0, 0.0])
    assert rigid_fit(line, line + 1.0)[2] < 1e-9


def test_quaternions_match_scipy_including_half_turns():
    rots = Rotation.concatenate([
        Rotation.random(500, random_state=3),
        Rotation.from_rotvec(np.pi * np.array([[1, -1, 0], [0, 0, 1], [0.3, -0.2, 0.9]])
                             / np.linalg.norm([[1, -1, 0], [0, 0, 1], [0.3, -0.2, 0.9]],
                                              axis=1)[:, None]),
    ])
    q = matrix_to_quat_xyzw(rots.as_matrix())
    assert (q[:, 3] >= 0).all()
    np.testing.assert_allclose(quat_xyzw_to_matrix(q), rots.as_matrix(), atol=1e-12)


def test_mirrored_quaternion_is_m_r_m():
    r = Rotation.random(20, random_state=4).as_matrix()
    q = mirror_quat_xyzw(matrix_to_quat_xyzw(r))
    np.testing.assert_allclose(quat_xyzw_to_matrix(q), MIRROR @ r @ MIRROR, atol=1e-12)
