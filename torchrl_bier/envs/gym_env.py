"""A single-vehicle Gymnasium view of the full UUV stack (for users of other RL libraries).

Same observation (``s_t``, 126 values), action (18 poles), reward, termination and
truncation as :func:`~torchrl_bier.envs.make_uuv_env` with ``num_envs=1``; build it with
``gymnasium.make("torchrl_bier:torchrl_bier/RexROV2-v0", scenario="train")``.
``render_mode="rgb_array"`` draws the episode so far (:guide:`docs/design-notes.md#envs-gym`).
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

__all__ = ["RENDER_MODES", "RexROV2GymEnv"]

#: The render modes of :class:`RexROV2GymEnv` (besides None, no rendering).
RENDER_MODES = ("rgb_array",)
#: Frame size of ``render_mode="rgb_array"`` (pixels: height, width).
FRAME_SHAPE = (480, 640)


class RexROV2GymEnv(gymnasium.Env):
    """Gymnasium environment: one RexROV2 with the pole-placement PID, the paper's task.

    ``step``'s ``info``: ``errors`` (6), ``e_l2``, ``applied_wrench`` (6), ``success``.
    Finite actions outside ``action_space`` are clipped to it; a NaN or inf entry raises
    ``ValueError`` and leaves the vehicle as it was.

    Args:
        scenario: a scenario name (:data:`~torchrl_bier.envs.scenarios.SCENARIOS`).
        dtype: simulation dtype (``torch.float32`` or ``torch.float64``); observations
            are ``float32`` numpy arrays either way.
        render_mode: None or ``"rgb_array"`` (:meth:`render` returns the frame;
            matplotlib).
        **env_kwargs: forwarded to :func:`~torchrl_bier.envs.make_uuv_env`.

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

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 20}  # 0.05 s steps

    def __init__(
        self,
        scenario: str = "train",
        *,
        dtype: torch.dtype = torch.float32,
        render_mode: str | None = None,
        **env_kwargs: Any,
    ):
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ValueError(
                f"render_mode must be None (no rendering) or one of {RENDER_MODES}, got "
                f"{render_mode!r}"
            )
        self._canvas = _Frame() if render_mode == "rgb_array" else None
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
        self.render_mode = render_mode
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
        if self._canvas is not None:
            self._canvas.reset(self._td, dt=float(self._env.base_env.dt))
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
        if self._canvas is not None:
            self._canvas.record(nxt)
        self._td = self._env.step_mdp(td)
        return obs, reward, terminated, truncated, info

    def render(self) -> np.ndarray | None:
        """The frame of the episode so far (``render_mode="rgb_array"``), ``uint8`` of shape
        ``[480, 640, 3]``; None without a render mode.

        Examples:
            >>> env = RexROV2GymEnv(render_mode="rgb_array")
            >>> _ = env.reset(seed=0)
            >>> frame = env.render()
            >>> frame.shape, frame.dtype
            ((480, 640, 3), dtype('uint8'))
        """
        if self._canvas is None:
            return None
        if self._td is None:
            raise RuntimeError("call reset() before render()")
        return self._canvas.draw()

    def close(self):
        self._env.close()
        if self._canvas is not None:
            self._canvas.close()
            self._canvas = None
        super().close()


class _Frame:
    """The ``rgb_array`` picture: the velocity and the attitude since the reset, against
    the set point, on a matplotlib Agg canvas (one figure per env, its lines updated)."""

    def __init__(self):
        try:
            from matplotlib.backends.backend_agg import FigureCanvasAgg
            from matplotlib.figure import Figure
        except ImportError as err:
            raise ImportError(
                'render_mode="rgb_array" draws with matplotlib, which is not installed: '
                'pip install "torchrl-bier[plots]"'
            ) from err
        h, w = FRAME_SHAPE
        self.fig = Figure(figsize=(w / 100, h / 100), dpi=100)
        self.canvas = FigureCanvasAgg(self.fig)
        self.ax_v, self.ax_a = self.fig.subplots(2, 1, sharex=True)
        names_v, names_a = ("u", "v", "w"), ("phi", "theta", "psi")
        self.lines_v = [self.ax_v.plot([], [], label=n)[0] for n in names_v]
        self.lines_a = [self.ax_a.plot([], [], label=n)[0] for n in names_a]
        self.ref_v = self.ax_v.plot([], [], "k--", lw=1, label="set point v_x")[0]
        self.ax_a.axhline(0.0, color="k", ls="--", lw=1, label="level")
        self.ax_v.set_ylabel("body velocity (m/s)")
        self.ax_a.set_ylabel("attitude (deg)")
        self.ax_a.set_xlabel("time (s)")
        for ax, where in ((self.ax_v, "center right"), (self.ax_a, "upper right")):
            ax.grid(alpha=0.3)
            ax.legend(loc=where, fontsize="small", ncol=4)
        self.title = self.fig.suptitle("")
        self.fig.tight_layout()

    def reset(self, td, *, dt: float) -> None:
        self.dt = dt
        self.rows: list[np.ndarray] = []
        self.status = ""
        self._add(td)

    def record(self, nxt) -> None:
        self._add(nxt)
        e_l2 = float(nxt.get("e_l2").reshape(()))
        done = " - success" if bool(nxt.get("success").reshape(())) else ""
        self.status = f"e_L2 {e_l2:.3f}{done}"

    def _add(self, td) -> None:
        nu = td.get("nu").reshape(6)[:3].double().cpu().numpy()
        euler = td.get("eta").reshape(6)[3:].double().cpu().numpy()
        v_x = float(td.get("setpoint").reshape(()))
        self.rows.append(np.concatenate([nu, np.degrees(euler), [v_x]]))

    def draw(self) -> np.ndarray:
        data = np.stack(self.rows)
        t = self.dt * np.arange(len(data))
        for i, line in enumerate(self.lines_v):
            line.set_data(t, data[:, i])
        for i, line in enumerate(self.lines_a):
            line.set_data(t, data[:, 3 + i])
        self.ref_v.set_data(t, data[:, 6])
        for ax in (self.ax_v, self.ax_a):
            ax.relim()
            ax.autoscale_view()
            ax.set_xlim(0.0, max(t[-1], 1.0))
        step = len(data) - 1
        self.title.set_text(f"RexROV2, t = {t[-1]:.2f} s (step {step})  {self.status}")
        self.canvas.draw()
        return np.asarray(self.canvas.buffer_rgba())[..., :3].copy()

    def close(self) -> None:
        self.fig.clear()
