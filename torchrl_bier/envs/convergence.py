"""Closed-loop reference episodes for the RK4 sub-step convergence study.

Episodes integrated with several sub-step counts, under a controller (open loop, yaw is
directionally unstable); see :guide:`docs/design-notes.md#envs-rexrov2`.

Examples:
    >>> traj = closed_loop_episode(1, "train", n=2, steps=3)
    >>> traj.shape
    torch.Size([3, 2, 12])
"""

from __future__ import annotations

import torch

from torchrl_bier.envs.current import current_velocity_ned
from torchrl_bier.envs.geometry import wrap_angle
from torchrl_bier.envs.params import RexROV2Params
from torchrl_bier.envs.rexrov2 import plant_step
from torchrl_bier.envs.scenarios import SCENARIOS, sample_scenario

__all__ = ["closed_loop_episode"]


def closed_loop_episode(
    substeps: int,
    scenario: str = "train",
    n: int = 4,
    steps: int = 500,
    params: RexROV2Params | None = None,
) -> torch.Tensor:
    """A whole episode of ``n`` vehicles under a PD controller on the task errors, in float64.

    Returns the trajectory ``[steps, n, 12]`` of ``[eta, nu]`` after each 0.05 s control
    step.
    """
    dt64 = torch.float64
    params = RexROV2Params() if params is None else params
    g = torch.Generator().manual_seed(0)
    s = sample_scenario(SCENARIOS[scenario], n, generator=g, dtype=dt64)
    eta = torch.zeros(n, 6, dtype=dt64)
    eta[:, 2], eta[:, 3:] = 40.0, s.orientation
    nu, om = torch.zeros(n, 6, dtype=dt64), torch.zeros(n, 6, dtype=dt64)
    cur = current_velocity_ned(*s.current.unbind(-1))
    m = torch.tensor(params.effective_inertia, dtype=dt64)
    pt = params.tensors(dtype=dt64)
    traj = []
    for _ in range(steps):
        err = torch.cat([nu[:, :1] - s.setpoint, nu[:, 1:3]], -1)
        a = -m * torch.cat([err, wrap_angle(eta[:, 3:]) + 2.0 * nu[:, 3:]], -1)
        eta, nu, om, _ = plant_step(
            eta, nu, om, a, cur, pt, dt=0.05, substeps=substeps, time_constant=0.05
        )
        traj.append(torch.cat([eta, nu], -1))
    return torch.stack(traj)
