"""RexROV2 parameters: every number of the simulator, with its source, converted to NED/FRD once.

:class:`RexROV2Params` stores the *source* values of the public ``uuvsimulator/rexrov2``
and ``uuvsimulator/uuv_simulator`` files (each field checkable against its file; the
files, frames and derived values: :guide:`docs/rexrov2.md`) and exposes the simulator quantities
in NED (world) / FRD (body) axes as cached read-only float64 arrays;
:meth:`RexROV2Params.tensors` packs them into :class:`RexROV2Tensors` for
:mod:`torchrl_bier.envs.dynamics`.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import NamedTuple

import numpy as np
import torch

from torchrl_bier.envs.thrusters import thruster_allocation_matrix

__all__ = ["RexROV2Params", "RexROV2Tensors", "FLU_TO_FRD_3", "FLU_TO_FRD_6"]

#: diag(1, -1, -1): converts 3-vectors (and, as P X P, tensors) between FLU and FRD.
FLU_TO_FRD_3 = np.diag([1.0, -1.0, -1.0])
#: diag(1, -1, -1, 1, -1, -1): converts wrenches / twists / TAM rows between FLU and
#: FRD.
FLU_TO_FRD_6 = np.diag([1.0, -1.0, -1.0, 1.0, -1.0, -1.0])

# Source added-mass matrix (FRD, row-major, rexrov2.gazebo.xacro); slightly asymmetric.
_ADDED_MASS_SOURCE = (
    779.79,
    -6.8773,
    -103.32,
    8.5426,
    -165.54,
    -7.8033,
    -6.8773,
    1222.0,
    51.29,
    409.44,
    -5.8488,
    62.726,
    -103.32,
    51.29,
    3659.9,
    6.1112,
    -386.42,
    10.774,
    8.5426,
    409.44,
    6.1112,
    534.9,
    -10.027,
    21.019,
    -165.54,
    -5.8488,
    -386.42,
    -10.027,
    842.69,
    -1.1162,
    -7.8033,
    62.726,
    10.775,
    21.019,
    -1.1162,
    224.32,
)


class RexROV2Tensors(NamedTuple):
    """The parameters as tensors of one dtype/device, precomputed for the dynamics (all FRD/NED).

    Fields:
        mass_matrix: ``M = M_RB + M_A`` [6, 6] (symmetric, positive definite).
        mass_matrix_inv: ``M^-1`` [6, 6].
        linear_damping: diagonal of ``D_L`` [6].
        quadratic_damping: diagonal of ``D_Q`` [6].
        weight_minus_buoyancy: ``W - B`` (scalar tensor, N).
        restoring_moment_arm: ``W r_g - B r_b`` [3] (N m).
        tam: thruster allocation matrix [6, n_thrusters] (FRD rows).
        tam_pinv: its Moore-Penrose pseudo-inverse [n_thrusters, 6].
        rotor_constant: ``k`` of ``thrust = k |omega| omega`` (scalar tensor).
        max_thrust: per-thruster thrust limit (scalar tensor, N).
        thruster_time_constant: rotor lag time constant (scalar tensor, s).
    """

    mass_matrix: torch.Tensor
    mass_matrix_inv: torch.Tensor
    linear_damping: torch.Tensor
    quadratic_damping: torch.Tensor
    weight_minus_buoyancy: torch.Tensor
    restoring_moment_arm: torch.Tensor
    tam: torch.Tensor
    tam_pinv: torch.Tensor
    rotor_constant: torch.Tensor
    max_thrust: torch.Tensor
    thruster_time_constant: torch.Tensor


@dataclasses.dataclass(frozen=True)
class RexROV2Params:
    """Every physical parameter of the RexROV2, as published, with NED/FRD views.

    Fields hold the source values in the source frame (the field name says which); the
    properties return the simulator quantities in FRD axes, computed once per instance.

    Keyword Args:
        mass: rigid-body mass m (kg).
        inertia_flu: (ixx, iyy, izz, ixy, ixz, iyz) about base_link, FLU (kg m^2), as
            URDF writes them.
        added_mass_frd: 36 row-major entries of M_A in FRD, as published (slightly
            asymmetric; :attr:`added_mass` symmetrises).
        linear_damping, quadratic_damping: diagonals of D_L and D_Q, FRD (positive).
        volume, rho, gravity: displaced volume (m^3), water density (kg/m^3), g (m/s^2).
        r_g_flu, r_b_flu: centres of gravity and buoyancy in FLU (m).
        thruster_positions_flu: 6 thruster positions (m), FLU.
        thruster_rpy_deg: 6 orientations (roll, pitch, yaw, degrees; R = Rz Ry Rx),
            thrust along the thruster's local +x.
        rotor_constant: k in ``thrust = k |omega| omega``.
        thruster_time_constant: first-order rotor lag time constant (s).
        max_thrust: per-thruster thrust limit (N).

    Examples:
        >>> p = RexROV2Params()
        >>> round(float(p.mass_matrix[0, 0]), 2), p.thruster_allocation_matrix.shape
        (2642.66, (6, 6))
        >>> p.tensors(dtype=torch.float64).mass_matrix_inv.shape
        torch.Size([6, 6])
    """

    mass: float = 1862.87
    inertia_flu: tuple[float, ...] = (525.39, 794.20, 691.23, 1.44, 33.41, 2.6)
    added_mass_frd: tuple[float, ...] = _ADDED_MASS_SOURCE
    linear_damping: tuple[float, ...] = (74.82, 69.48, 728.4, 268.8, 309.77, 105.0)
    quadratic_damping: tuple[float, ...] = (
        748.22,
        992.53,
        1821.01,
        672.0,
        774.44,
        523.27,
    )
    volume: float = 1.83826
    rho: float = 1028.0
    gravity: float = 9.81
    r_g_flu: tuple[float, float, float] = (0.0, 0.0, 0.0)
    r_b_flu: tuple[float, float, float] = (0.0, 0.0, 0.3)
    thruster_positions_flu: tuple[tuple[float, float, float], ...] = (
        (0.4878, 0.0, 0.2373),
        (-0.8217, 0.0, 0.589),
        (0.8654, -0.5322, 0.5332),
        (0.8654, 0.5322, 0.5332),
        (-0.7076, 0.5129, 0.2404),
        (-0.7076, -0.5129, 0.2404),
    )
    thruster_rpy_deg: tuple[tuple[float, float, float], ...] = (
        (0.0, 0.0, 90.0),
        (0.0, -75.0, 0.0),
        (0.0, -67.5, 90.0),
        (0.0, 67.5, 90.0),
        (0.0, 0.0, 25.0),
        (0.0, 0.0, -25.0),
    )
    rotor_constant: float = 0.026546960744430276
    thruster_time_constant: float = 0.05
    max_thrust: float = 1540.0

    def __post_init__(self) -> None:
        _check_source_fields(self)
        _require(
            self,
            "added_mass_frd",
            bool(np.all(np.linalg.eigvalsh(self.mass_matrix) > 0)),
            "M_RB + M_A positive definite",
        )
        _require(
            self,
            "thruster_positions_flu",
            np.linalg.matrix_rank(self.thruster_allocation_matrix) == 6,
            "thruster poses whose allocation matrix has rank 6",
        )

    # ------------------------------------------------------------------ FRD views
    @functools.cached_property
    def inertia(self) -> np.ndarray:
        """Inertia matrix about the body origin in FRD, ``I_frd = P I_flu P`` [3, 3]."""
        ixx, iyy, izz, ixy, ixz, iyz = self.inertia_flu
        i_flu = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        return _ro(FLU_TO_FRD_3 @ i_flu @ FLU_TO_FRD_3)

    @functools.cached_property
    def r_g(self) -> np.ndarray:
        """Centre of gravity in FRD (m) [3]."""
        return _ro(FLU_TO_FRD_3 @ np.asarray(self.r_g_flu, dtype=float))

    @functools.cached_property
    def r_b(self) -> np.ndarray:
        """Centre of buoyancy in FRD (m) [3]."""
        return _ro(FLU_TO_FRD_3 @ np.asarray(self.r_b_flu, dtype=float))

    @property
    def weight(self) -> float:
        """W = m g (N)."""
        return self.mass * self.gravity

    @property
    def buoyancy(self) -> float:
        """B = rho g V (N)."""
        return self.rho * self.gravity * self.volume

    @functools.cached_property
    def rigid_body_mass_matrix(self) -> np.ndarray:
        """M_RB = [[m I, -m S(r_g)], [m S(r_g), I_o]] in FRD [6, 6]."""
        s = _skew_np(self.r_g)
        m = np.zeros((6, 6))
        m[:3, :3] = self.mass * np.eye(3)
        m[:3, 3:] = -self.mass * s
        m[3:, :3] = self.mass * s
        m[3:, 3:] = self.inertia
        return _ro(m)

    @functools.cached_property
    def added_mass(self) -> np.ndarray:
        """Added mass M_A in FRD, symmetrised ``(A + A^T) / 2`` [6, 6]."""
        a = np.asarray(self.added_mass_frd, dtype=float).reshape(6, 6)
        return _ro(0.5 * (a + a.T))

    @functools.cached_property
    def mass_matrix(self) -> np.ndarray:
        """M = M_RB + M_A in FRD [6, 6]."""
        return _ro(self.rigid_body_mass_matrix + self.added_mass)

    @functools.cached_property
    def effective_inertia(self) -> np.ndarray:
        """diag(M_RB + M_A) [6]: the per-DoF inertia that scales the pole-placement gains."""
        return _ro(np.diag(self.mass_matrix).copy())

    @functools.cached_property
    def thruster_allocation_matrix_flu(self) -> np.ndarray:
        """TAM in FLU, column j = [d_j ; r_j x d_j], d_j = R(rpy_j) e_x [6, n]."""
        tam = thruster_allocation_matrix(
            torch.tensor(self.thruster_positions_flu, dtype=torch.float64),
            torch.tensor(self.thruster_rpy_deg, dtype=torch.float64).deg2rad(),
        )
        return _ro(tam.numpy())

    @functools.cached_property
    def thruster_allocation_matrix(self) -> np.ndarray:
        """TAM in FRD (rows Fx Fy Fz Mx My Mz of the FRD wrench) [6, n]."""
        return _ro(FLU_TO_FRD_6 @ self.thruster_allocation_matrix_flu)

    @functools.cached_property
    def max_axis_wrench(self) -> np.ndarray:
        """Largest pure wrench per FRD axis under pinv allocation and per-thruster saturation [6].

        ``max_thrust / max_j |pinv(TAM)[j, i]|`` for axis i (about Fx 2694 N, Fy 1600 N,
        Fz 3060 N, Mx 1864, My 2649, Mz 2989 N m).
        """
        pinv = np.linalg.pinv(self.thruster_allocation_matrix)
        return _ro(self.max_thrust / np.abs(pinv).max(axis=0))

    # -------------------------------------------------------------------- tensors
    def tensors(
        self, *, dtype: torch.dtype = torch.float32, device: torch.device | str = "cpu"
    ) -> RexROV2Tensors:
        """The parameters as a :class:`RexROV2Tensors` bundle (computed in float64, then cast)."""
        key = (dtype, str(torch.device(device)))
        cache = self.__dict__.setdefault("_tensor_cache", {})
        if key not in cache:

            def t(x):
                return torch.tensor(np.asarray(x, dtype=float), dtype=torch.float64).to(
                    device=device, dtype=dtype
                )

            tam = self.thruster_allocation_matrix
            cache[key] = RexROV2Tensors(
                mass_matrix=t(self.mass_matrix),
                mass_matrix_inv=t(np.linalg.inv(self.mass_matrix)),
                linear_damping=t(self.linear_damping),
                quadratic_damping=t(self.quadratic_damping),
                weight_minus_buoyancy=t(self.weight - self.buoyancy),
                restoring_moment_arm=t(
                    self.weight * self.r_g - self.buoyancy * self.r_b
                ),
                tam=t(tam),
                tam_pinv=t(np.linalg.pinv(tam)),
                rotor_constant=t(self.rotor_constant),
                max_thrust=t(self.max_thrust),
                thruster_time_constant=t(self.thruster_time_constant),
            )
        return cache[key]


def _ro(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


def _skew_np(a) -> np.ndarray:
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def _require(params: RexROV2Params, name: str, ok: bool, allowed: str) -> None:
    if not ok:
        raise ValueError(
            f"RexROV2Params.{name}={getattr(params, name)!r} is invalid: expected {allowed}."
        )


def _check_source_fields(p: RexROV2Params) -> None:
    """The signs and sizes of the source fields (the derived checks follow)."""
    _require(p, "mass", p.mass > 0, "mass > 0")
    _require(p, "volume", p.volume >= 0, "volume >= 0")
    _require(p, "rho", p.rho >= 0, "rho >= 0")
    _require(p, "gravity", p.gravity >= 0, "gravity >= 0")
    _require(
        p,
        "inertia_flu",
        len(p.inertia_flu) == 6,
        "6 values (ixx, iyy, izz, ixy, ixz, iyz)",
    )
    _require(p, "added_mass_frd", len(p.added_mass_frd) == 36, "36 row-major values")
    for name in ("linear_damping", "quadratic_damping"):
        vals = getattr(p, name)
        _require(p, name, len(vals) == 6 and all(v >= 0 for v in vals), "6 values >= 0")
    _require(p, "r_g_flu", len(p.r_g_flu) == 3, "3 values")
    _require(p, "r_b_flu", len(p.r_b_flu) == 3, "3 values")
    n = len(p.thruster_positions_flu)
    _require(
        p,
        "thruster_positions_flu",
        n >= 6 and all(len(x) == 3 for x in p.thruster_positions_flu),
        ">= 6 positions of 3 values (the allocation needs rank 6)",
    )
    _require(
        p,
        "thruster_rpy_deg",
        len(p.thruster_rpy_deg) == n and all(len(x) == 3 for x in p.thruster_rpy_deg),
        "one (roll, pitch, yaw) triple per thruster",
    )
    _require(p, "rotor_constant", p.rotor_constant > 0, "rotor_constant > 0")
    _require(
        p,
        "thruster_time_constant",
        p.thruster_time_constant > 0,
        "thruster_time_constant > 0",
    )
    _require(p, "max_thrust", p.max_thrust > 0, "max_thrust > 0")
