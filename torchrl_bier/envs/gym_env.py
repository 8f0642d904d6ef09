"""A single-vehicle Gymnasium view of the full UUV stack (for users of other RL libraries).

Same observation (``s_t``, 126 values), action (18 poles), reward, termination and
truncation as :func:`~torchrl_bier.envs.make_uuv_env` with ``num_envs=1``. Register it
with :func:`~torchrl_bier.envs.gym_registration.register_envs` (done on ``import
torchrl_bier.envs``) and build it with ``gymnasium.make("torchrl_bier/RexROV2-v0",
scenario="train")``.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
import torch
from gymnasium import spaces

from torchrl_bier.checks import check_finite
from torchrl_bier.envs.factory import make_uuv_env
from torchrl_bier.envs.observation import STATE_SIZE
from torchrl_bier.envs.pid import NUM_POLES

__all__ = ["RexROV2GymEnv"]


class RexROV2GymEnv(gymnasium.Env):
    """Gymnasium environment: one RexROV2 with the pole-placement PID, the paper's task.

    Args:
        scenario: ``"train"``, ``"baseline"`` or ``"s1"`` .. ``"s6"``.
        dtype: simulation dtype (``torch.float32`` or ``torch.float64``); observations
            are returned as ``float32`` numpy arrays in either case.
        render_mode: only None is supported.
        **env_kwargs: forwarded to :func:`~torchrl_bier.envs.make_uuv_env`.

    ``step`` returns ``info`` with ``errors`` (6), ``e_l2``, ``applied_wrench`` (6) and
    ``success``. Finite actions outside ``action_space`` are clipped to it (the
    observation's ``a_{t-1}`` records the clipped poles); a NaN or inf entry raises a
    ``ValueError`` naming the entries, and the vehicle is left as it was (the next valid
    step continues as if the bad call had not been made).

    Examples:
        >>> import gymnasium, torchrl_bier.envs
        >>> env = gymnasium.make("torchrl_bier/RexROV2-v0")
        >>> obs, info = env.reset(seed=0)
        >>> obs.shape
        (126,)
        >>> obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        >>> sorted(info)
        ['applied_wrench', 'e_l2', 'errors', 'success']
    """

    metadata = {"render_modes": []}

    def __init__(
        self,
        scenario: str = "train",
        *,
        dtype: torch.dtype = torch.float32,
        render_mode: str | None = None,
        **env_kwargs: Any,
    ):
        if render_mode is not None:
            raise ValueError(
                f"render_mode must be None (no rendering), got {render_mode!r}"
            )
        env_kwargs.pop("num_envs", None)
        self._env = make_uuv_env(scenario, num_envs=1, dtype=dtype, **env_kwargs)
        spec = self._env.full_action_spec["action"]
        self._dtype = spec.dtype
        low = spec.space.low.reshape(-1)[:NUM_POLES].cpu().numpy().astype(np.float32)
        high = spec.space.high.reshape(-1)[:NUM_POLES].cpu().numpy().astype(np.float32)
        self.action_space = spaces.Box(low=low, high=high, dtype=np.float32)
        self.observation_space = spaces.Box(
            -np.inf, np.inf, shape=(STATE_SIZE,), dtype=np.float32
        )
        self.render_mode = None
        self._low64 = torch.as_tensor(low, dtype=torch.float64)
        self._high64 = torch.as_tensor(high, dtype=torch.float64)
        self._allowed = (
            f"18 pole time constants in [{float(low.min()):g}, {float(high.max()):g}] s "
            f"(finite values outside are clipped to the action space)"
        )
        self._td = None

    def _obs(self, td) -> np.ndarray:
        return td.get("observation").reshape(STATE_SIZE).to(torch.float32).cpu().numpy()

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self._env.set_seed(int(seed))
        self._td = self._env.reset()
        return self._obs(self._td), {}

    def step(self, action):
        if self._td is None:
            raise RuntimeError("call reset() before step()")
        # float64 first: a finite float64 pole too large for float32 is clipped, not
        # made inf
        a = torch.as_tensor(np.asarray(action, dtype=np.float64))
        if a.numel() != NUM_POLES:
            raise ValueError(f"action must hold 18 poles, got shape {tuple(a.shape)}")
        a = a.reshape(NUM_POLES)
        check_finite(a, name="action", allowed=self._allowed)
        a = a.clamp(self._low64, self._high64).to(self._dtype)
        td = self._td
        td.set("action", a.reshape(1, NUM_POLES).to(td.device))
        td = self._env.step(td)
        nxt = td.get("next")
        reward = float(nxt.get("reward").reshape(()))
        terminated = bool(nxt.get("terminated").reshape(()))
        truncated = bool(nxt.get("truncated").reshape(()))
        info = {
            "errors": nxt.get("errors").reshape(6).cpu().numpy(),
            "e_l2": float(nxt.get("e_l2").reshape(())),
            "applied_wrench": nxt.get("applied_wrench").reshape(6).cpu().numpy(),
            "success": bool(nxt.get("success").reshape(())),
        }
        obs = self._obs(nxt)
        self._td = self._env.step_mdp(td)
        return obs, reward, terminated, truncated, info

    def close(self):
        self._env.close()
        super().close()
