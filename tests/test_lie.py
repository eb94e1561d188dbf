"""Tests of planner.core.lie's quaternion conversions: one order each side, Pinocchio agrees."""

import numpy as np
import pinocchio as pin

from planner.core.lie import (
    IDENTITY_WXYZ,
    quaternion_wxyz_to_rotation,
    quaternion_xyzw_to_rotation,
    rotation_to_quaternion_wxyz,
    wxyz_to_xyzw,
    xyzw_to_wxyz,
)


def _unit(rng, shape):
    q = rng.normal(size=shape + (4,))
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def test_the_orders_are_inverse_and_keep_the_batch_shape(rng):
    q = _unit(rng, (5, 3))
    np.testing.assert_array_equal(xyzw_to_wxyz(wxyz_to_xyzw(q)), q)
    assert wxyz_to_xyzw(q).shape == q.shape
    np.testing.assert_array_equal(wxyz_to_xyzw(IDENTITY_WXYZ), [0.0, 0.0, 0.0, 1.0])


def test_pinocchio_reads_the_scalar_last_order_as_the_same_rotation(rng):
    for wxyz in _unit(rng, (10,)):
        # pin.Quaternion(vector) takes its coefficients scalar last, pin.Quaternion(w, x, y, z)
        # scalar first: both are the rotation of the scalar-first quaternion here
        pinned = pin.Quaternion(wxyz_to_xyzw(wxyz)).toRotationMatrix()
        np.testing.assert_allclose(pinned, pin.Quaternion(*wxyz).toRotationMatrix(), atol=1e-15)
        np.testing.assert_allclose(quaternion_wxyz_to_rotation(wxyz), pinned, atol=1e-14)
        np.testing.assert_allclose(quaternion_xyzw_to_rotation(wxyz_to_xyzw(wxyz)), pinned,
                                   atol=1e-14)


def test_matrix_round_trip_is_the_quaternion_up_to_sign(rng):
    q = _unit(rng, (50,))
    back = rotation_to_quaternion_wxyz(quaternion_wxyz_to_rotation(q))
    np.testing.assert_allclose(back, q * np.sign(q[:, :1]), atol=1e-14)
    assert np.all(back[:, 0] >= 0.0)


def test_a_configuration_holds_the_base_quaternion_scalar_last(paper_robot, rng):
    wxyz = _unit(rng, ())
    q = paper_robot.configuration(np.zeros(3), wxyz, np.zeros(paper_robot.n_joints))
    np.testing.assert_array_equal(q[3:7], wxyz_to_xyzw(wxyz))
    data = paper_robot.model.createData()
    pin.forwardKinematics(paper_robot.model, data, q)
    np.testing.assert_allclose(data.oMi[1].rotation, quaternion_wxyz_to_rotation(wxyz),
                               atol=1e-14)
