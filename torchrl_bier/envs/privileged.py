"""Privileged simulator state for an asymmetric critic (Pinto et al. 2018).

:class:`PrivilegedState` writes ``"privileged"`` ``[N, 4]``: the water current's
velocity in the body frame (``R(phi, theta, psi)^T v_c``, m/s, FRD) and the surge set
point (m/s). Only the critic reads it (``agent.privileged_critic``); the actor, and so a
deployed policy, never does (:guide:`docs/design-notes.md#agents-privileged-critic`).
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.data import Composite, Unbounded
from torchrl.envs.transforms import Transform

from torchrl_bier.envs.geometry import rotation_matrix

__all__ = ["PRIVILEGED_KEY", "PRIVILEGED_SIZE", "PrivilegedState", "privileged_vector"]

#: Key of the privileged entry (a root key, stored with each transition).
PRIVILEGED_KEY = "privileged"
#: Its width: body-frame current (3) and the surge set point (1).
PRIVILEGED_SIZE = 4


def privileged_vector(
    eta: torch.Tensor, current_ned: torch.Tensor, setpoint: torch.Tensor
) -> torch.Tensor:
    """``[R(euler)^T v_c, v_x]`` ``[..., 4]`` (pure).

    Args:
        eta: ``[..., 6]`` NED position and Euler angles.
        current_ned: ``[..., 3]`` the current's velocity (NED, m/s).
        setpoint: ``[..., 1]`` surge set point (m/s).

    Examples:
        >>> import math
        >>> eta = torch.tensor([0.0, 0, 0, 0, 0, math.pi / 2])  # heading east
        >>> v = privileged_vector(eta, torch.tensor([0.0, 1, 0]), torch.tensor([0.5]))
        >>> [round(float(x), 6) + 0.0 for x in v]  # an eastward current is dead ahead
        [1.0, 0.0, 0.0, 0.5]
    """
    rot = rotation_matrix(eta[..., 3:6])
    body = (rot.transpose(-1, -2) @ current_ned.unsqueeze(-1)).squeeze(-1)
    return torch.cat([body, setpoint.to(body.dtype)], dim=-1)


class PrivilegedState(Transform):
    """TorchRL transform writing :func:`privileged_vector` under ``"privileged"``.

    Reads the base env's ``"eta"``, ``"current_ned"`` and ``"setpoint"`` (after a reset
    and after each step); every other key passes through.

    Args:
        out_key: where the vector is written.

    Examples:
        >>> from torchrl_bier.envs import make_uuv_env
        >>> env = make_uuv_env("train", num_envs=2, seed=0, privileged_state=True)
        >>> env.reset()["privileged"].shape
        torch.Size([2, 4])
    """

    def __init__(self, *, out_key: str = PRIVILEGED_KEY):
        super().__init__(in_keys=[], out_keys=[out_key])
        self.out_key = out_key

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        eta = observation_spec["eta"]
        observation_spec[self.out_key] = Unbounded(
            shape=(*observation_spec.shape, PRIVILEGED_SIZE),
            dtype=eta.dtype,
            device=observation_spec.device,
        )
        return observation_spec

    def _write(self, data: TensorDictBase) -> TensorDictBase:
        value = privileged_vector(
            data.get("eta"), data.get("current_ned"), data.get("setpoint")
        )
        return data.set(self.out_key, value)

    def _step(
        self, tensordict: TensorDictBase, next_tensordict: TensorDictBase
    ) -> TensorDictBase:
        return self._write(next_tensordict)

    def _reset(
        self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase
    ) -> TensorDictBase:
        return self._write(tensordict_reset)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        """Writes the vector for a tensordict holding the base env's keys."""
        return self._write(tensordict)
