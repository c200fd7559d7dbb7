"""Quaternion algebra and frames: known answers and properties."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from handbench.kinematics import (
    EarthFrame,
    convert_earth_frame,
    quat_angle_between,
    quat_conj,
    quat_from_acc_mag,
    quat_from_axis_angle,
    quat_from_matrix,
    quat_mul,
    quat_normalize,
    quat_rotate,
    quat_to_matrix,
)

S = np.sqrt(0.5)

unit_quats = st.lists(st.floats(-1, 1, allow_nan=False), min_size=4, max_size=4).filter(
    lambda v: np.linalg.norm(v) > 1e-3).map(lambda v: np.asarray(v) / np.linalg.norm(v))
# near-identity samples too (the ill-conditioned corner of many conversions)
near_identity = st.lists(st.floats(-1e-6, 1e-6), min_size=3, max_size=3).map(
    lambda v: np.concatenate([[1.0], v]) / np.linalg.norm(np.concatenate([[1.0], v])))
any_quat = st.one_of(unit_quats, near_identity)


@pytest.mark.parametrize("axis, vec, expected", [
    ([1, 0, 0], [0, 1, 0], [0, 0, 1]),   # +90° about x takes y to z
    ([0, 1, 0], [0, 0, 1], [1, 0, 0]),   # +90° about y takes z to x
    ([0, 0, 1], [1, 0, 0], [0, 1, 0]),   # +90° about z takes x to y
])
def test_rotate_90_about_each_axis(axis, vec, expected):
    q = quat_from_axis_angle(axis, np.pi / 2)
    np.testing.assert_allclose(quat_rotate(q, vec), expected, atol=1e-15)
    np.testing.assert_allclose(quat_to_matrix(q) @ vec, expected, atol=1e-15)


def test_180_degrees_and_identity():
    q = quat_from_axis_angle([0, 0, 1], np.pi)
    np.testing.assert_allclose(quat_rotate(q, [1, 0, 0]), [-1, 0, 0], atol=1e-15)
    np.testing.assert_allclose(quat_mul([1, 0, 0, 0], q), q)
    assert quat_angle_between(q, [1, 0, 0, 0]) == pytest.approx(np.pi)


@settings(max_examples=200, deadline=None)
@given(any_quat, any_quat)
def test_product_matches_scipy(p, q):
    ref = (Rotation.from_quat(p, scalar_first=True) * Rotation.from_quat(q, scalar_first=True))
    r = quat_mul(p, q)
    assert quat_angle_between(r, ref.as_quat(scalar_first=True)) < 1e-7
    np.testing.assert_allclose(np.linalg.norm(r), 1.0, atol=1e-12)


@settings(max_examples=200, deadline=None)
@given(any_quat)
def test_matrix_round_trip_and_sign(q):
    r = quat_to_matrix(q)
    np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
    back = quat_from_matrix(r)
    assert back[0] >= 0
    # q and -q are one rotation
    assert quat_angle_between(back, q) < 1e-7
    assert quat_angle_between(back, -q) < 1e-7
    np.testing.assert_allclose(quat_rotate(q, [0.3, -1.2, 2.0]), r @ [0.3, -1.2, 2.0], atol=1e-12)
    np.testing.assert_allclose(quat_mul(q, quat_conj(q)), [1, 0, 0, 0], atol=1e-12)


def test_from_acc_mag_known_pose(rng):
    # a sensor turned by q reads gravity and field rotated by q*; the estimate must return q
    for q in Rotation.random(20, random_state=1).as_quat(scalar_first=True):
        acc = quat_rotate(quat_conj(q), [0, 0, 9.81])
        mag = quat_rotate(quat_conj(q), [22.0, 0.0, -41.0])  # north and down, NWU
        assert quat_angle_between(quat_from_acc_mag(acc, mag), q) < 1e-9


def test_from_acc_mag_errors():
    with pytest.raises(ValueError, match="accelerometer"):
        quat_from_acc_mag([0, 0, 0], [1, 0, 0])
    with pytest.raises(ValueError, match="parallel"):
        quat_from_acc_mag([0, 0, 9.8], [0, 0, -3])
    with pytest.raises(ValueError):
        quat_normalize([0, 0, 0, 0])


def test_earth_frames_static_pose():
    # a sensor aligned with NWU: its x axis points north.  In ENU north is +y.
    q_nwu = np.array([1.0, 0, 0, 0])
    q_enu = convert_earth_frame(q_nwu, EarthFrame.NWU, EarthFrame.ENU)
    np.testing.assert_allclose(q_enu, [S, 0, 0, S], atol=1e-15)  # BROAD's [cos45, 0, 0, sin45] ⊗ q
    np.testing.assert_allclose(quat_rotate(q_enu, [1, 0, 0]), [0, 1, 0], atol=1e-15)
    # in NED the sensor's z axis (up) points to -z (down), x stays north
    q_ned = convert_earth_frame(q_nwu, EarthFrame.NWU, EarthFrame.NED)
    np.testing.assert_allclose(quat_rotate(q_ned, [0, 0, 1]), [0, 0, -1], atol=1e-15)
    np.testing.assert_allclose(quat_rotate(q_ned, [1, 0, 0]), [1, 0, 0], atol=1e-15)
    # round trip, and q_NWU = q_z(−90°) ⊗ q_ENU (REFERENCES)
    q = Rotation.random(random_state=3).as_quat(scalar_first=True)
    back = convert_earth_frame(convert_earth_frame(q, EarthFrame.NWU, EarthFrame.ENU),
                               EarthFrame.ENU, EarthFrame.NWU)
    assert quat_angle_between(back, q) < 1e-12
    q_e = convert_earth_frame(q, EarthFrame.NWU, EarthFrame.ENU)
    assert quat_angle_between(quat_mul(quat_from_axis_angle([0, 0, 1], -np.pi / 2), q_e), q) < 1e-12


@pytest.mark.parametrize("shapes", [
    ((300, 4), (300, 4)),  # rows
    ((4,), (300, 4)), ((300, 4), (4,)),  # one quaternion with many
    ((1, 300, 4), (7, 300, 4)), ((7, 1, 4), (7, 300, 4)),  # broadcast along either axis
    ((300, 7, 4), (7, 4)),  # the hand model's segments
    ("swapped", (7, 300, 4)),  # a view with other strides
    ((2, 3, 60, 4), (2, 3, 60, 4)),  # three leading axes
], ids=["rows", "one-left", "one-right", "axis-0", "axis-1", "segments", "strided", "3d"])
def test_compiled_product_and_rotation_are_numpys_bits(monkeypatch, shapes):
    """Many rows run compiled (kinematics._quat_kernels): every broadcasting case gives, bit for
    bit, what the numpy expressions give, and the same shape."""
    import handbench.kinematics.quaternion as qm

    rng = np.random.default_rng(5)
    make = lambda s, w: rng.normal(size=s[:-1] + (w,))  # noqa: E731
    if shapes[0] == "swapped":
        p = np.swapaxes(rng.normal(size=(300, 7, 4)), 0, 1)
        q = make(shapes[1], 4)
    else:
        p, q = make(shapes[0], 4), make(shapes[1], 4)
    v = make(shapes[1], 3)
    vl = make(shapes[0], 3) if shapes[0] != "swapped" else v
    got_mul, got_rot, got_rot_l = quat_mul(p, q), quat_rotate(p, v), quat_rotate(q, vl)
    monkeypatch.setattr(qm, "_COMPILED_ROWS", 10 ** 12)  # the numpy path, on the same operands
    want_mul, want_rot, want_rot_l = quat_mul(p, q), quat_rotate(p, v), quat_rotate(q, vl)
    for got, want in ((got_mul, want_mul), (got_rot, want_rot), (got_rot_l, want_rot_l)):
        assert got.shape == want.shape
        np.testing.assert_array_equal(got, want)
    # and the numbers are right: the product against scipy's composition
    np.testing.assert_allclose(
        Rotation.from_quat(np.broadcast_to(got_mul, got_mul.shape).reshape(-1, 4), scalar_first=True).as_matrix(),
        (Rotation.from_quat(np.broadcast_to(p, got_mul.shape).reshape(-1, 4), scalar_first=True)
         * Rotation.from_quat(np.broadcast_to(q, got_mul.shape).reshape(-1, 4), scalar_first=True)).as_matrix(),
        atol=1e-12)
