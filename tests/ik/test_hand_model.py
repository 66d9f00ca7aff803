"""The Pinocchio hand model: structure, limits, marker frames, Jacobians, URDF round trip."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from bridge.errors import CalibrationError
from bridge.ik import JOINT_NAMES, JOINTS, Calibration, HandModel
from bridge.ik.solver import stacked_jacobian
from bridge.markerset import default_markerset


def test_27_dof_in_joint_name_order(default_model):
    m = default_model.model
    assert (m.nq, m.nv) == (28, 27)
    assert tuple(m.names[2:]) == JOINT_NAMES
    assert [m.joints[m.getJointId(n)].idx_v for n in JOINT_NAMES] == list(range(6, 27))


def test_limits_come_from_the_joint_table(default_model):
    m = default_model.model
    np.testing.assert_array_equal(m.lowerPositionLimit[7:], [j.lower_rad for j in JOINTS])
    np.testing.assert_array_equal(m.upperPositionLimit[7:], [j.upper_rad for j in JOINTS])


def test_a_frame_per_marker_on_its_segment(default_model):
    m = default_model.model
    ms = default_markerset()
    assert len(default_model.marker_frame_ids) == len(ms)
    for name, fid in zip(ms.names, default_model.marker_frame_ids):
        frame = m.frames[int(fid)]
        assert frame.name == f"marker_{name}"
        seg = default_model.marker_segment[name]
        assert m.names[frame.parentJoint] == default_model.segment_joint[seg]
    # the triad rides the palm (the free-flyer), the fingertips their distal phalanx
    assert default_model.marker_segment["BackHand1"] == "palm"
    assert default_model.marker_segment["IndexTip"] == "index_distal"


def test_flexion_bends_towards_the_palm(default_model):
    q0 = default_model.configuration(np.eye(3), np.zeros(3), np.zeros(21))
    q1 = q0.copy()
    q1[7 + JOINT_NAMES.index("index_pip_flexion")] = np.radians(60)
    tip = default_model.markerset.index("IndexTip")
    y0 = default_model.marker_positions_mm(q0)[tip, 1]
    y1 = default_model.marker_positions_mm(q1)[tip, 1]
    assert y1 < y0 - 5  # the palm faces -Y in the palm frame


def test_marker_jacobians_match_finite_differences(default_model):
    m, d = default_model.model, default_model.model.createData()
    rng = np.random.default_rng(0)
    q = pin.randomConfiguration(m, np.r_[-np.ones(7), m.lowerPositionLimit[7:]],
                                np.r_[np.ones(7), m.upperPositionLimit[7:]])
    pin.computeJointJacobians(m, d, q)
    pin.updateFramePlacements(m, d)
    ids = default_model.marker_frame_ids
    p = np.array([d.oMf[int(i)].translation for i in ids])
    jac = stacked_jacobian(d.J, p, default_model.support.astype(float)[:, None, :])
    eps = 1e-7
    for v in rng.choice(m.nv, size=10, replace=False):
        dq = np.zeros(m.nv)
        dq[v] = eps
        pin.framesForwardKinematics(m, d, pin.integrate(m, q, dq))
        p1 = np.array([d.oMf[int(i)].translation for i in ids])
        np.testing.assert_allclose((p1 - p).ravel() / eps, jac[:, v], atol=1e-5)


def test_urdf_round_trip(tmp_path, default_model):
    path = default_model.export_urdf(tmp_path / "hand.urdf")
    loaded = pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer())
    assert loaded.nv == 27
    q = default_model.configuration(np.eye(3), np.zeros(3), np.zeros(21))
    q[7:] = np.radians(np.linspace(-10, 40, 21))
    d1, d2 = default_model.model.createData(), loaded.createData()
    pin.framesForwardKinematics(default_model.model, d1, q)
    q2 = pin.neutral(loaded)
    q2[:7] = q[:7]
    for name, v in zip(JOINT_NAMES, q[7:]):
        q2[loaded.joints[loaded.getJointId(name)].idx_q] = v
    pin.framesForwardKinematics(loaded, d2, q2)
    for fid in default_model.marker_frame_ids:
        name = default_model.model.frames[int(fid)].name
        np.testing.assert_allclose(d2.oMf[loaded.getFrameId(name)].translation,
                                   d1.oMf[int(fid)].translation, atol=1e-7)
    assert loaded.lowerPositionLimit[loaded.joints[loaded.getJointId("index_pip_flexion")]
                                     .idx_q] == pytest.approx(JOINTS[7].lower_rad, abs=1e-8)


def test_calibration_of_another_marker_set_is_refused():
    from dataclasses import replace

    other = replace(default_markerset(), name="glove21")
    with pytest.raises(CalibrationError, match="glove21"):
        HandModel.build(Calibration.default(), markerset=other)
