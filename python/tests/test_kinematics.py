"""selfmotion.Kinematics against finite differences, numpy and the Rust tests' reference values."""

from __future__ import annotations

import math

import numpy as np
import pytest

import selfmotion
from selfmotion import errors

from helpers import ROOT, random_configs


def test_iiwa7_model_facts(kin: selfmotion.Kinematics) -> None:
    assert kin.dof == 7
    assert kin.joint_names == ["A1", "A2", "A3", "A4", "A5", "A6", "A7"]
    np.testing.assert_allclose(kin.upper[[0, 1, 6]], np.radians([170, 120, 175]))
    np.testing.assert_allclose(kin.lower, -kin.upper)
    assert kin.velocity_limits.shape == (7,) and np.all(kin.velocity_limits > 0)
    assert kin.n_groups == 4 and kin.groups[0] == [0, 1, 2]


def test_fk_matches_rust_reference_values(kin: selfmotion.Kinematics) -> None:
    # crates/kinematics/tests/frames.rs: straight up, and A4 at 90°.
    T = kin.fk(np.zeros(7))
    assert T.shape == (4, 4) and T.dtype == np.float64
    np.testing.assert_allclose(T[:3, 3], [0, 0, 1.266], atol=1e-12)
    np.testing.assert_allclose(T[:3, :3], np.eye(3), atol=1e-12)
    q = np.zeros(7)
    q[3] = math.pi / 2
    np.testing.assert_allclose(kin.fk(q)[:3, 3], [-0.526, 0, 0.74], atol=1e-12)


def _rotvec(R: np.ndarray) -> np.ndarray:
    angle = math.acos(max(-1.0, min(1.0, (np.trace(R) - 1) / 2)))
    if angle < 1e-12:
        return np.zeros(3)
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    return w * angle / (2 * math.sin(angle))


def test_jacobian_agrees_with_finite_differences(kin: selfmotion.Kinematics, rng: np.random.Generator) -> None:
    h = 1e-6
    for q in random_configs(kin, rng, 25):
        J = kin.jacobian(q)
        assert J.shape == (6, 7)
        R0 = kin.fk(q)[:3, :3]
        for i in range(7):
            dq = np.zeros(7)
            dq[i] = h
            Tp, Tm = kin.fk(q + dq), kin.fk(q - dq)
            np.testing.assert_allclose(J[:3, i], (Tp[:3, 3] - Tm[:3, 3]) / (2 * h), atol=1e-7)
            w = (_rotvec(Tp[:3, :3] @ R0.T) - _rotvec(Tm[:3, :3] @ R0.T)) / (2 * h)
            np.testing.assert_allclose(J[3:, i], w, atol=1e-6)
        np.testing.assert_array_equal(kin.position_jacobian(q), J[:3])


def test_singular_values_match_numpy(kin: selfmotion.Kinematics, rng: np.random.Generator) -> None:
    for q in random_configs(kin, rng, 25):
        s = kin.singular_values(q)
        assert s.shape == (6,)
        assert np.all(np.diff(s) <= 1e-12), "descending"
        np.testing.assert_allclose(s, np.linalg.svd(kin.jacobian(q), compute_uv=False), atol=1e-7)


def test_nullspace_is_an_orthonormal_basis_of_null_jp(kin: selfmotion.Kinematics, rng: np.random.Generator) -> None:
    for q in random_configs(kin, rng, 25):
        N = kin.nullspace(q)
        assert N.shape == (7, 4)
        np.testing.assert_allclose(kin.position_jacobian(q) @ N, 0, atol=1e-10)
        np.testing.assert_allclose(N.T @ N, np.eye(4), atol=1e-10)


def test_group_vectors_are_unit_null_space_motions(kin: selfmotion.Kinematics, rng: np.random.Generator) -> None:
    for q in random_configs(kin, rng, 25):
        G = kin.group_vectors(q)
        assert G.shape == (7, 4)
        Jp = kin.position_jacobian(q)
        for g in range(4):
            v = G[:, g]
            norm = np.linalg.norm(v)
            assert norm == pytest.approx(1.0, abs=1e-9) or norm == 0.0
            np.testing.assert_allclose(Jp @ v, 0, atol=1e-9)
        # Group 4 is A7 alone: turning the flange about its own axis.
        assert abs(G[6, 3]) == pytest.approx(1.0, abs=1e-9)


def test_group_vector_signs_are_continuous_along_a_motion(kin: selfmotion.Kinematics) -> None:
    q = np.array([0.2, 0.6, -0.3, -1.1, 0.4, 0.9, 0.1])
    kin.reset()
    prev = kin.group_vectors(q)
    for k in range(1, 50):
        cur = kin.group_vectors(q + 0.01 * k * np.array([1, -1, 1, 0.5, -0.5, 1, 0]))
        assert np.all(np.sum(cur * prev, axis=0) > 0.5)
        prev = cur


def test_sequences_are_accepted_like_arrays(kin: selfmotion.Kinematics) -> None:
    q = [0.1, 0.2, 0.3, -0.4, 0.5, 0.6, 0.7]
    np.testing.assert_array_equal(kin.fk(q), kin.fk(np.array(q)))


def test_wrong_shape_raises_value_error_naming_q(kin: selfmotion.Kinematics) -> None:
    with pytest.raises(ValueError, match="`q`.*shape"):
        kin.fk(np.zeros(6))
    with pytest.raises(ValueError, match="`q`"):
        kin.jacobian(np.zeros((7, 1)))


def test_any_real_dtype_is_converted_to_float64(kin: selfmotion.Kinematics) -> None:
    q = np.array([0.5, 1.0, -0.25, -1.5, 0.75, 1.25, 0.0])  # exact in float16/float32
    for dtype in (np.float16, np.float32, np.longdouble):
        np.testing.assert_array_equal(kin.fk(q.astype(dtype)), kin.fk(q))
    whole = np.array([0, 1, 0, -1, 0, 1, 0])
    for dtype in (np.int8, np.int32, np.int64, np.uint8):
        np.testing.assert_array_equal(kin.jacobian(np.abs(whole).astype(dtype)), kin.jacobian(np.abs(whole).astype(float)))
    np.testing.assert_array_equal(kin.fk(whole.astype(np.int64)), kin.fk(whole.astype(np.float64)))


def test_non_real_dtypes_raise_type_error_naming_q(kin: selfmotion.Kinematics) -> None:
    for bad in (np.zeros(7, dtype=bool), np.zeros(7, dtype=complex), np.array(["a"] * 7), np.zeros(7, dtype=object)):
        with pytest.raises(TypeError, match="`q`.*real"):
            kin.fk(bad)
    with pytest.raises(TypeError, match="`q`"):
        kin.fk("not joints")


def test_batches_of_configurations_give_stacked_results(kin: selfmotion.Kinematics) -> None:
    rng = np.random.default_rng(3)
    qs = rng.uniform(-1.0, 1.0, (5, 7))
    for method, shape in (
        (kin.fk, (4, 4)), (kin.jacobian, (6, 7)), (kin.position_jacobian, (3, 7)),
        (kin.singular_values, (6,)), (kin.nullspace, (7, 4)), (kin.group_residuals, (4,)),
    ):
        batch = method(qs)
        assert batch.shape == (5, *shape) and batch.dtype == np.float64, method
        for i, q in enumerate(qs):
            np.testing.assert_array_equal(batch[i], method(q))
    kin.reset()
    batch = kin.group_vectors(qs)
    kin.reset()
    one_by_one = np.stack([kin.group_vectors(q) for q in qs])
    np.testing.assert_array_equal(batch, one_by_one)  # signs continue along the batch as over calls
    links = kin.link_poses(qs.astype(np.float32))
    assert len(links) == len(kin.link_poses(qs[0])) and links[-1].shape == (5, 4, 4)
    np.testing.assert_allclose(links[-1][2], kin.fk(qs[2].astype(np.float32)), atol=1e-12)
    assert kin.fk(np.zeros((0, 7))).shape == (0, 4, 4)
    np.testing.assert_array_equal(kin.fk(qs.tolist()), kin.fk(qs))
    with pytest.raises(ValueError, match="`q`.*shape"):
        kin.fk(np.zeros((5, 6)))
    bad = qs.copy()
    bad[3, 2] = np.inf
    with pytest.raises(ValueError, match="`q`.*not finite"):
        kin.jacobian(bad)


def test_non_finite_joints_raise_value_error(kin: selfmotion.Kinematics) -> None:
    q = np.zeros(7)
    q[4] = np.nan
    with pytest.raises(ValueError, match="`q`.*element 4"):
        kin.fk(q)


def test_from_urdf_reads_the_shipped_model() -> None:
    k = selfmotion.Kinematics.from_urdf(ROOT / "urdf" / "iiwa7.urdf", base="link_0", tip="link_ee")
    np.testing.assert_allclose(k.fk(np.zeros(7))[:3, 3], [0, 0, 1.266], atol=1e-12)


def test_bad_urdf_raises_model_error() -> None:
    with pytest.raises(errors.ModelError):
        selfmotion.Kinematics.from_urdf(ROOT / "tests" / "urdf" / "not_xml.urdf")
    with pytest.raises(errors.ModelError):
        selfmotion.Kinematics.from_urdf(ROOT / "urdf" / "iiwa7.urdf", tip="no_such_link")
    with pytest.raises(errors.SelfmotionError):
        selfmotion.Kinematics.from_urdf(ROOT / "does-not-exist.urdf")


def test_bad_groups_raise_config_error() -> None:
    with pytest.raises(errors.ConfigError):
        selfmotion.Kinematics.iiwa7(groups=[[0, 9]])
