"""What a run's task tells the trainer: its environment (the UUV stack or a gymnasium
MuJoCo task), what the episode tracker reads, how the untrained actor starts and which
evaluation metric ranks the policies.

:func:`make_task` gives a :class:`UUVTask` or a :class:`GymTask`; the trainer asks it
rather than branching on the task itself.

Examples:
    >>> from torchrl_bier.training.config import apply_overrides, get_preset
    >>> cfg = get_preset("uuv-quick")
    >>> env = make_task_env(cfg, num_envs=2, seed=0)
    >>> env.observation_spec["observation"].shape
    torch.Size([2, 126])
    >>> task = make_task(apply_overrides(cfg, ["task.error_scale=5"]))
    >>> task.best_metric, task.tracker_keywords()
    ('norm_return_mean', {'error_key': 'e_l2', 'success_key': 'success', 'error_scale': 5.0})
    >>> make_task(get_preset("hopper")).best_metric
    'return_mean'
"""

from __future__ import annotations

import abc

from torchrl.envs import DoubleToFloat, EnvBase, GymEnv, SerialEnv, TransformedEnv

from torchrl_bier.agents.sac import SACAgent, make_sac_agent, zero_action_mean_
from torchrl_bier.envs.pid import RESIDUAL_ACTION_DIMS
from torchrl_bier.training.config import TrainConfig


def _make_gym(task: str, device: str) -> EnvBase:
    return TransformedEnv(GymEnv(task, device=device), DoubleToFloat())


def uuv_env_kwargs(config: TrainConfig) -> dict:
    """The :func:`~torchrl_bier.envs.make_uuv_env` arguments a UUV policy of ``config``
    acts through.

    The training env, every evaluation env and a shipped policy's env take these, so
    that a policy always sees the observation and the action mapping it was trained
    with.

    Examples:
        >>> from torchrl_bier.training.config import get_preset
        >>> sorted(uuv_env_kwargs(get_preset("uuv-quick")))
        ['action_mode', 'normalize_observation', 'observation_frames',
        'observation_integral', 'residual_scale']
    """
    kwargs = {
        "normalize_observation": config.normalize_observation,
        "action_mode": config.action_mode,
        "residual_scale": config.residual_scale,
        "observation_frames": config.observation_frames,
        "observation_integral": config.observation_integral,
    }
    # the residual box's options, only where set (the defaults build today's env)
    if config.residual_scale_dof:
        kwargs["residual_scale"] = list(config.residual_scale_dof)
    if config.residual_base != "tuned":
        from torchrl_bier.envs import residual_base_poles

        kwargs["base_poles"] = residual_base_poles(config.residual_base)
    return kwargs


def make_task_env(
    config: TrainConfig,
    *,
    num_envs: int | None = None,
    seed: int | None = None,
    scenario: str | None = None,
) -> EnvBase:
    """Builds the (batched) environment of ``config.task``.

    Args:
        config: the run's configuration.
        num_envs: overrides ``config.num_envs`` (evaluation uses other sizes).
        seed: seeds the environment (``config.seed`` when ``None``).
        scenario: UUV scenario (``config.scenario`` when ``None``); ignored for MuJoCo.

    A UUV env of a run with ``agent.privileged_critic`` also writes ``"privileged"``
    (what its critics read).
    """
    num_envs = config.num_envs if num_envs is None else num_envs
    seed = config.seed if seed is None else seed
    if config.is_uuv:
        from torchrl_bier.envs import make_uuv_env

        return make_uuv_env(
            scenario or config.scenario,
            num_envs=num_envs,
            device=config.device,
            seed=seed,
            compile=config.compile_env and num_envs == config.num_envs,
            task=config.uuv_task,
            privileged_state=config.agent.privileged_critic,
            **uuv_env_kwargs(config),
        )
    if num_envs == 1:
        env = _make_gym(config.task, config.device)
    else:
        task, device = config.task, config.device
        env = SerialEnv(num_envs, lambda: _make_gym(task, device))
    env.set_seed(seed)
    return env


def observation_dim(env: EnvBase) -> int:
    return env.observation_spec["observation"].shape[-1]


def make_task_agent(config: TrainConfig) -> SACAgent:
    """The SAC agent a run of ``config`` trains, untrained (its shapes from the task's env).

    What a checkpoint or a shipped policy is loaded into.
    """
    env = make_task_env(config, num_envs=1, seed=0)
    try:
        return make_sac_agent(
            observation_spec_or_dim=env.observation_spec,
            action_spec=env.action_spec,
            config=config.agent,
            device=config.device,
        )
    finally:
        env.close()


class Task(abc.ABC):
    """What the trainer asks of a run's task (the base of :class:`UUVTask` and
    :class:`GymTask`).

    Args:
        config: the run's configuration.
    """

    #: The key of the periodic evaluation's metrics that ranks the policies.
    best_metric: str

    def __init__(self, config: TrainConfig) -> None:
        self.config = config

    @abc.abstractmethod
    def tracker_keywords(self) -> dict:
        """The :class:`~torchrl_bier.training.episodes.EpisodeTracker` keywords: what its
        episodes read besides the return."""

    def prepare_actor(self, actor) -> None:
        """Sets the untrained actor's start (by default: as built)."""
        return None  # the default start: the actor as built


class GymTask(Task):
    """A gymnasium MuJoCo task (``config.task``, e.g. ``"Hopper-v5"``): no tracking error
    nor success; its policies are ranked by their mean evaluation return."""

    best_metric = "return_mean"

    def tracker_keywords(self) -> dict:
        return {"error_key": None, "success_key": None}


class UUVTask(Task):
    """The RexROV2 tracking task: the tracker reads the error norm ``e_l2`` (the
    normalised return with the run's C2, ``config.uuv_task.error_scale``) and the success
    flag; policies are ranked by the Table-1 normalised return; a residual action starts
    at zero, so that the untrained deterministic policy is the fixed PID."""

    best_metric = "norm_return_mean"

    def tracker_keywords(self) -> dict:
        return {
            "error_key": "e_l2",
            "success_key": "success",
            "error_scale": float(self.config.uuv_task.error_scale),
        }

    def prepare_actor(self, actor) -> None:
        if self.config.action_mode in RESIDUAL_ACTION_DIMS:
            zero_action_mean_(actor)


def make_task(config: TrainConfig) -> Task:
    """The task object of ``config``: a :class:`UUVTask` or a :class:`GymTask`."""
    return UUVTask(config) if config.is_uuv else GymTask(config)
