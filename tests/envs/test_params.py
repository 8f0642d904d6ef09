"""RexROV2Params: published numbers, frame conversions, derived quantities, validation."""

import dataclasses

import numpy as np
import pytest
import torch

from torchrl_bier.envs.params import RexROV2Params

# rexrov2_control/config/TAM.yaml (FLU; rows Fx Fy Fz Mx My Mz; columns thrusters 0..5)
PUBLISHED_TAM_FLU = np.array(
    [
        [0.0, 0.258819, 0.0, 0.0, 0.906308, 0.906308],
        [1.0, 0.0, 0.382684, 0.382684, 0.422618, -0.422618],
        [0.0, 0.965926, 0.923879, -0.923879, 0.0, 0.0],
        [-0.2373, 0.0, -0.695736, -0.695736, -0.101597, 0.101597],
        [0.0, 0.946146, -0.799525, 0.799525, 0.217876, 0.217876],
        [0.4878, 0.0, 0.331174, 0.331174, -0.763890, 0.763890],
    ]
)


def test_tam_from_poses_matches_published_tam():
    p = RexROV2Params()
    np.testing.assert_allclose(
        p.thruster_allocation_matrix_flu, PUBLISHED_TAM_FLU, atol=1.5e-6
    )
    # FRD rows are the FLU rows times diag(1, -1, -1, 1, -1, -1)
    np.testing.assert_allclose(
        p.thruster_allocation_matrix,
        np.diag([1, -1, -1, 1, -1, -1]) @ PUBLISHED_TAM_FLU,
        atol=1.5e-6,
    )
    assert np.linalg.matrix_rank(p.thruster_allocation_matrix) == 6
    assert np.linalg.cond(p.thruster_allocation_matrix) == pytest.approx(2.88, abs=0.01)


def test_mass_matrix_derived_values():
    p = RexROV2Params()
    m = p.mass_matrix
    np.testing.assert_allclose(
        np.diag(m), [2642.66, 3084.87, 5522.77, 1060.29, 1636.89, 915.55], atol=0.01
    )
    np.testing.assert_allclose(m, m.T, atol=0)
    assert np.all(np.linalg.eigvalsh(m) > 0)
    # symmetrisation of the published added mass: (A + A^T)/2, source entry (5,2) =
    # 10.775 vs (2,5) = 10.774
    assert p.added_mass[2, 5] == pytest.approx(10.7745)


def test_frame_conversion_of_inertia_and_buoyancy_centre():
    p = RexROV2Params()
    ixx, iyy, izz, ixy, ixz, iyz = p.inertia_flu
    expected = np.array([[ixx, -ixy, -ixz], [-ixy, iyy, iyz], [-ixz, iyz, izz]])
    np.testing.assert_allclose(p.inertia, expected)
    np.testing.assert_allclose(p.r_b, [0.0, 0.0, -0.3])
    np.testing.assert_allclose(p.rigid_body_mass_matrix[:3, :3], p.mass * np.eye(3))
    np.testing.assert_allclose(p.rigid_body_mass_matrix[3:, 3:], p.inertia)


def test_hydrostatics():
    p = RexROV2Params()
    assert p.weight == pytest.approx(18274.75, abs=0.01)
    assert p.buoyancy == pytest.approx(18538.26, abs=0.01)
    assert p.buoyancy - p.weight == pytest.approx(263.5, abs=0.05)


def test_max_axis_wrench_matches_reference():
    p = RexROV2Params()
    np.testing.assert_allclose(
        p.max_axis_wrench, [2694, 1600, 3060, 1864, 2649, 2989], atol=1.0
    )
    # at the limit one thruster is exactly saturated and none exceeds it
    pinv = np.linalg.pinv(p.thruster_allocation_matrix)
    for i in range(6):
        f = pinv[:, i] * p.max_axis_wrench[i]
        assert np.abs(f).max() == pytest.approx(p.max_thrust)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_tensor_bundle(dtype):
    p = RexROV2Params()
    t = p.tensors(dtype=dtype)
    assert t.mass_matrix.dtype == dtype
    tol = 1e-5 if dtype == torch.float32 else 1e-12
    torch.testing.assert_close(
        t.mass_matrix @ t.mass_matrix_inv, torch.eye(6, dtype=dtype), atol=tol, rtol=0
    )
    torch.testing.assert_close(
        t.tam @ t.tam_pinv, torch.eye(6, dtype=dtype), atol=tol * 10, rtol=0
    )
    assert float(t.weight_minus_buoyancy) == pytest.approx(
        p.weight - p.buoyancy, rel=1e-6
    )
    torch.testing.assert_close(
        t.restoring_moment_arm, torch.tensor([0.0, 0.0, 0.3 * p.buoyancy], dtype=dtype)
    )
    assert p.tensors(dtype=dtype) is t  # cached


@pytest.mark.parametrize(
    "field,value",
    [
        ("mass", 0.0),
        ("mass", -1.0),
        ("volume", -1.0),
        ("linear_damping", (1.0,) * 5),
        ("quadratic_damping", (-1.0,) * 6),
        ("rotor_constant", 0.0),
        ("thruster_time_constant", 0.0),
        ("max_thrust", -5.0),
        ("inertia_flu", (1.0, 2.0)),
        ("thruster_positions_flu", ((0.0, 0.0, 0.0),) * 6),  # rank-deficient allocation
    ],
)
def test_bad_parameters_raise_value_error_naming_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        dataclasses.replace(RexROV2Params(), **{field: value})


def test_params_are_frozen_and_hashable():
    p = RexROV2Params()
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.mass = 1.0
    assert hash(p) == hash(RexROV2Params())
    with pytest.raises(ValueError):
        p.mass_matrix[0, 0] = 1.0  # read-only views
