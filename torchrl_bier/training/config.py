"""Typed training configuration, named presets and command-line overrides.

Every default of a training run lives here (the agent's hyper-parameters live in
:class:`torchrl_bier.agents.sac.SACAgentConfig`, which this module nests). A preset is a
function returning a fresh :class:`TrainConfig` (plain dataclasses); any field of it can
be overridden from the command line with ``key=value`` pairs using dotted paths
(``buffer.kind=cer``, ``agent.lr=1e-3``, ``total_frames=20000``). The overrides are
merged by OmegaConf, as in TorchRL's Hydra-configured examples: the preset becomes a
structured config (:func:`omegaconf.OmegaConf.structured`), each value is parsed by
OmegaConf's grammar and type-checked against its field, and the result is converted back
to the dataclasses. :meth:`TrainConfig.validate` then checks ranges and choices. Every
error in the user's input is a :class:`ConfigError` naming the key and what it accepts
(the command line exits with status 2 on it).

Examples:
    >>> from torchrl_bier.training.config import get_preset, apply_overrides
    >>> cfg = get_preset("uuv-quick")
    >>> cfg = apply_overrides(cfg, ["buffer.kind=cer", "seed=3"])
    >>> cfg.buffer.kind, cfg.seed
    ('cer', 3)
"""

from __future__ import annotations

import dataclasses
import math
import typing
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import yaml
from omegaconf import DictConfig, ListConfig, OmegaConf
from omegaconf.errors import ConfigKeyError, OmegaConfBaseException

from torchrl_bier.agents.parameter_noise import ParameterNoiseConfig
from torchrl_bier.agents.sac import SACAgentConfig
from torchrl_bier.checks import check_choice, check_int, check_number
from torchrl_bier.envs.baseline import RESIDUAL_BASES
from torchrl_bier.envs.pid import ACTION_MODES, DEFAULT_RESIDUAL_SCALE
from torchrl_bier.envs.scenarios import SCENARIOS
from torchrl_bier.envs.task import UUVTaskConfig
from torchrl_bier.replay_buffers import REPLAY_BUFFER_KINDS
from torchrl_bier.samplers import BIERSampler
from torchrl_bier.storages import BIERStorage
from torchrl_bier.storages.defaults import BIER_DEFAULTS, BIERSettings

#: The tasks the trainer knows. ``"uuv"`` is the RexROV2 pole-placement task of the
#: paper; the others are the gymnasium MuJoCo tasks of the paper's ablation (section VI,
#: today ``-v5``).
MUJOCO_TASKS = (
    "InvertedPendulum-v5",
    "InvertedDoublePendulum-v5",
    "Hopper-v5",
    "Walker2d-v5",
    "HalfCheetah-v5",
)
TASKS = ("uuv",) + MUJOCO_TASKS

#: Replay buffers selectable with ``buffer.kind`` (see
#: :func:`torchrl_bier.make_replay_buffer`).
BUFFER_KINDS = REPLAY_BUFFER_KINDS
EXPLORATION_KINDS = ("param_noise", "none")
# the paper's sigma_0, delta, alpha (section V-B)
_NOISE = ParameterNoiseConfig()


class ConfigError(ValueError):
    """The user's input is invalid: a preset name, a ``key=value`` override, a field's value or
    range, a resume with another configuration, a file or a policy that does not exist.

    The message names the key (or the file) and what is allowed. ``torchrl-bier`` prints
    it and exits with status 2; any other exception is a bug and shows its traceback.
    """


@dataclass(frozen=True)
class BufferConfig(BIERSettings):
    """Replay-buffer settings: the buffer kind, its capacity, and every BIER setting.

    Every field of :class:`~torchrl_bier.storages.defaults.BIERSettings` (declared once
    there, with its default and source: the paper's, or a documented reading) is a field
    of this section, so ``torchrl-bier train buffer.<field>=...`` reaches every storage
    and sampler setting of BIER. Frozen: the command line replaces the section with a
    modified copy.

    Attributes:
        kind: one of :data:`BUFFER_KINDS`.
        capacity: capacity of the main memory (B1 for BIER, the single memory
            otherwise).
    """

    kind: str = "bier"
    capacity: int = BIER_DEFAULTS.sequential_capacity

    def settings(self) -> BIERSettings:
        """The BIER settings of this section."""
        return BIERSettings(
            **{name: getattr(self, name) for name in BIERSettings.__dataclass_fields__}
        )

    def validate(self) -> None:
        if self.kind not in BUFFER_KINDS:
            raise ValueError(
                f"buffer.kind must be one of {BUFFER_KINDS}, got {self.kind!r}."
            )
        check_int("buffer.capacity", self.capacity, minimum=1)
        # BIER's own checks (names and ranges) by building its pieces on nothing
        try:
            BIERStorage(sequential_capacity=1, **self.settings().storage_kwargs())
            BIERSampler(**self.settings().sampler_kwargs())
        except (TypeError, ValueError) as err:
            raise type(err)(f"buffer.{err}") from None


@dataclass
class ExplorationConfig:
    """Exploration settings: the paper's adaptive parameter-space noise (section V-B) or none.

    With ``"none"`` the SAC policy explores by its own stochasticity only.
    """

    kind: str = "param_noise"
    sigma_init: float = _NOISE.sigma_init
    delta: float = _NOISE.delta
    alpha: float = _NOISE.alpha

    def validate(self) -> None:
        if self.kind not in EXPLORATION_KINDS:
            raise ValueError(
                f"exploration.kind must be one of {EXPLORATION_KINDS}, got {self.kind!r}."
            )
        if self.sigma_init <= 0:
            raise ValueError(
                f"exploration.sigma_init must be > 0, got {self.sigma_init}."
            )
        if self.delta <= 0:
            raise ValueError(f"exploration.delta must be > 0, got {self.delta}.")
        if self.alpha <= 1.0:
            raise ValueError(f"exploration.alpha must be > 1, got {self.alpha}.")


@dataclass
class TrainConfig:
    """One training run: task, agent, buffer, schedule, evaluation, logging and checkpoints.

    The defaults are the paper's UUV run (one vehicle, 500 steps a batch, 5,000 random
    warm-up steps, one update per step, SAC v1, BIER, parameter noise); the presets change
    only what they name. Step counts are environment steps, all envs counted.

    Attributes:
        task: ``"uuv"`` or a gymnasium MuJoCo id from :data:`MUJOCO_TASKS`.
        scenario: UUV training scenario (``"train"``: the paper's distribution).
        num_envs: vehicles of one batched env (UUV), or gymnasium copies in a ``SerialEnv``.
        total_frames: steps in total; an upper bound when ``total_episodes`` is set.
        total_episodes: stop at the first collector batch after which this many training
            episodes have finished (0: off).
        frames_per_batch: steps per collector batch.
        init_random_frames: warm-up steps with uniformly random actions.
        utd_ratio: gradient updates per collected step.
        eval_every_frames, eval_episodes: evaluation period (0: none) and its episodes.
        keep_best: keep the policy of the best periodic evaluation in the run folder
            (``best_policy.pt``; :guide:`docs/design-notes.md#training-trainer`).
        checkpoint_every_updates: checkpoint period in updates (0: only at the end).
        log_dir: the run is written to ``log_dir/run_name``.
        tensorboard, progress: also log to TensorBoard; show a tqdm bar.
        normalize_observation: UUV: scale poles and wrench in the observation
            (:class:`torchrl_bier.envs.UUVObservation`;
            :guide:`docs/design-notes.md#training-config`). ``False``: raw values.
        uuv_task: UUV: reward and success rule
            (:class:`~torchrl_bier.envs.task.UUVTaskConfig`), ``task.<field>=...``.
        action_mode, residual_scale: UUV: ``"absolute"`` (the paper's 18 poles) or
            ``"residual"`` (``tau = clamp(tau_pid exp(kappa a))``, ``kappa`` > 0, default
            ``ln 3``); see :func:`~torchrl_bier.envs.make_uuv_env`.
        residual_scale_dof: UUV, residual modes: one ``kappa`` per DoF ``[u, v, w,
            phi, theta, psi]`` (6 numbers > 0) instead of ``residual_scale`` (empty: off).
        residual_base: UUV, residual modes: the poles of ``a = 0``, one of
            :data:`~torchrl_bier.envs.baseline.RESIDUAL_BASES` (``"tuned"``: the
            training-tuned PID; ``"train-current"``; ``"midpoint"``: between the two;
            ``"box-current"``: the PID tuned on train-current inside the midpoint box;
            ``"smooth"``: the mean-bound smooth fixed PID; ``"smooth-robust"``: the
            smooth fixed PID of the tables, its bound held on the worst 20 % of episodes;
            :guide:`docs/design-notes.md#envs-residual-base`).
        compile_env: UUV: ``torch.compile`` the training env's physics step.
        observation_frames: UUV: observation frames in the state, ``>= 2`` (2: the
            paper's ``o_t``, ``o_{t-1}``; 20: 1 s). Each one more appends an earlier
            ``o`` (42 values; :guide:`docs/design-notes.md#envs-observation-options`).
        observation_integral: UUV: append the PID's integral state (6 values, as the
            base PID's integral wrench over the wrench limit) to the state.

    The agent's ``agent.privileged_critic`` (UUV: the critics also read the body-frame
    current and the set point) and ``agent.caps_*`` (CAPS smoothness) are
    :class:`~torchrl_bier.agents.sac.SACAgentConfig`'s.
    """

    task: str = "uuv"
    scenario: str = "train"
    seed: int = 0
    device: str = "cpu"
    num_envs: int = 1
    total_frames: int = 1_500_000
    total_episodes: int = 0
    frames_per_batch: int = 500
    init_random_frames: int = 5_000
    utd_ratio: float = 1.0
    eval_every_frames: int = 50_000
    eval_episodes: int = 20
    keep_best: bool = True
    checkpoint_every_updates: int = 50_000
    log_dir: str = "runs"
    run_name: str = ""
    tensorboard: bool = False
    progress: bool = True
    normalize_observation: bool = True
    compile_env: bool = False
    action_mode: str = "absolute"
    residual_scale: float = DEFAULT_RESIDUAL_SCALE
    residual_scale_dof: list[float] = field(default_factory=list)
    residual_base: str = "tuned"
    observation_frames: int = 2
    observation_integral: bool = False
    uuv_task: UUVTaskConfig = field(default_factory=UUVTaskConfig)
    agent: SACAgentConfig = field(default_factory=SACAgentConfig)
    buffer: BufferConfig = field(default_factory=BufferConfig)
    exploration: ExplorationConfig = field(default_factory=ExplorationConfig)

    @property
    def is_uuv(self) -> bool:
        return self.task == "uuv"

    def resolved_run_name(self) -> str:
        if self.run_name:
            return self.run_name
        task = "uuv" if self.is_uuv else self.task.split("-")[0].lower()
        return f"{task}-{self.buffer.kind}-seed{self.seed}"

    def validate(self) -> TrainConfig:
        """Checks every field; raises :class:`ConfigError` naming the field and what it allows."""
        try:
            self._validate()
        except (TypeError, ValueError) as err:
            if isinstance(err, ConfigError):
                raise
            raise ConfigError(str(err)) from None
        return self

    def _validate(self) -> None:
        if self.task not in TASKS:
            raise ValueError(f"task must be one of {TASKS}, got {self.task!r}.")
        check_choice("scenario", self.scenario, SCENARIOS)
        check_int("num_envs", self.num_envs, minimum=1)
        check_int("total_frames", self.total_frames, minimum=1)
        check_int("frames_per_batch", self.frames_per_batch, minimum=1)
        if self.frames_per_batch % self.num_envs:
            raise ValueError(
                f"frames_per_batch ({self.frames_per_batch}) must be a multiple of num_envs "
                f"({self.num_envs})."
            )
        if self.total_frames % self.frames_per_batch:
            raise ValueError(
                f"total_frames ({self.total_frames}) must be a multiple of frames_per_batch "
                f"({self.frames_per_batch})."
            )
        for name in (
            "total_episodes",
            "init_random_frames",
            "eval_every_frames",
            "checkpoint_every_updates",
        ):
            check_int(name, getattr(self, name), minimum=0)
        check_choice("action_mode", self.action_mode, ACTION_MODES)
        check_number("residual_scale", self.residual_scale, low=0.0, low_open=True)
        self._validate_residual_box()
        self._validate_uuv_options()
        if not isinstance(self.uuv_task, UUVTaskConfig):
            raise ValueError(
                f"uuv_task must be a UUVTaskConfig, got {type(self.uuv_task).__name__}."
            )
        if not self.utd_ratio > 0:
            raise ValueError(f"utd_ratio must be > 0, got {self.utd_ratio}.")
        check_int("eval_episodes", self.eval_episodes, minimum=1)
        if self.agent.batch_size > self.buffer.capacity:
            raise ValueError(
                f"agent.batch_size ({self.agent.batch_size}) must not exceed buffer.capacity "
                f"({self.buffer.capacity})."
            )
        self._validate_per()
        self.buffer.validate()
        self.exploration.validate()
        self.agent.validate()

    def _validate_per(self) -> None:
        """The loss terms that prioritised replay's stock SAC loss does not have."""
        for name in ("action_prior", "caps_temporal", "caps_spatial"):
            if self.buffer.kind == "per" and getattr(self.agent, name) > 0:
                raise ValueError(
                    f"agent.{name}={getattr(self.agent, name)} cannot go with buffer."
                    "kind='per': prioritised weights take TorchRL's stock SAC loss, "
                    f"which has no such term; set agent.{name}=0 (the UUV presets use "
                    "agent.action_prior=0.01)."
                )

    def _validate_residual_box(self) -> None:
        check_choice("residual_base", self.residual_base, RESIDUAL_BASES)
        dof = list(self.residual_scale_dof)
        if dof and (len(dof) != 6 or not all(math.isfinite(k) and k > 0 for k in dof)):
            raise ValueError(
                "residual_scale_dof must be empty or 6 finite numbers > 0 (one kappa per "
                f"DoF u, v, w, phi, theta, psi), got {dof}."
            )
        if (dof or self.residual_base != "tuned") and self.action_mode == "absolute":
            raise ValueError(
                "residual_scale_dof and residual_base are used by the residual action "
                "modes only; set action_mode=residual (or residual_dof)."
            )

    def _validate_uuv_options(self) -> None:
        """The UUV-only options: in range, and off for a MuJoCo task."""
        check_int("observation_frames", self.observation_frames, minimum=2)
        if not isinstance(self.observation_integral, bool):
            raise TypeError(
                f"observation_integral must be a bool, got {self.observation_integral!r}."
            )
        if self.is_uuv:
            return
        for name, off in (
            ("observation_frames", 2),
            ("observation_integral", False),
            ("agent.privileged_critic", False),
        ):
            value = getattr(self.agent if "." in name else self, name.split(".")[-1])
            if value != off:
                raise ValueError(
                    f"{name}={value} is a UUV option; task={self.task!r} needs "
                    f"{name}={off}."
                )

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TrainConfig:
        """The configuration saved by :meth:`to_dict` (a checkpoint's, a shipped policy's).

        Merged into the defaults by OmegaConf with its type checks; keys this version
        does not know (a field since removed) are ignored, missing ones take their
        defaults.
        """
        schema = _schema(cls())
        return OmegaConf.to_object(OmegaConf.merge(schema, _known(schema, data)))


def _known(schema: DictConfig, data: dict[str, Any]) -> dict[str, Any]:
    """The entries of ``data`` whose keys ``schema`` has (recursively into sections)."""
    out = {}
    for key, value in data.items():
        if key not in schema:
            continue
        node = schema[key]
        if isinstance(node, DictConfig) and isinstance(value, dict):
            value = _known(node, value)
        out[key] = value
    return out


# --------------------------------------------------------------------------------------------
# Presets
# --------------------------------------------------------------------------------------------
def _uuv_paper() -> TrainConfig:
    """The paper's UUV run: 3000 episodes (at most 500 steps each), one vehicle, SAC v1 with each Q
    network regressed on the whole mini-batch (Eq. 13), BIER with B1's trajectory
    sequences, parameter noise.

    The paper gives no warm-up length nor update-to-data ratio: we read one update per
    step and 5,000 random warm-up steps (10 episodes).
    """
    return TrainConfig(  # the other fields' defaults are the paper's (see TrainConfig)
        total_episodes=3000,  # total_frames = 3000 x 500 is then an upper bound
        eval_episodes=100,
        compile_env=True,
        agent=SACAgentConfig(full_batch_critics=True, shuffle_batch=False),
    )


#: The UUV presets' actor prior toward ``a = 0`` (the tuned PID): ``agent.action_prior``, from
#: the learning pilot and ``uuv-prior-main`` (:guide:`docs/REPRODUCTION.md`).
UUV_ACTION_PRIOR = 0.01
#: ``kappa`` of the UUV presets' residual poles: ln 1.5 (an action of +-1 scales a pole by 1.5
#: or 1/1.5), from the uuv-objective-scale and uuv-objective-k15 studies (ln 3 moved the poles
#: by ~1.8x where the headroom needs small changes; :guide:`docs/REPRODUCTION.md`).
UUV_RESIDUAL_SCALE = math.log(1.5)


def _uuv_quick() -> TrainConfig:
    """A real but short UUV run for a laptop CPU (the README's main job).

    16 vehicles, 32,000 steps, one update every two steps. BIER, the networks and the
    optimiser are the paper's; SAC v2 with automatic temperature, no parameter noise, a
    normalised observation, BIER scaled to the run,
    ``task.success_mode="terminal_value"``, ``action_mode="residual"`` with ``kappa = ln
    1.5`` (:data:`UUV_RESIDUAL_SCALE`) and an actor prior toward the PID
    (:data:`UUV_ACTION_PRIOR`) are not (why:
    :guide:`docs/design-notes.md#training-config`). ``uuv-paper`` keeps all of the paper's
    settings.
    """
    return TrainConfig(
        action_mode="residual",
        residual_scale=UUV_RESIDUAL_SCALE,
        uuv_task=UUVTaskConfig(success_mode="terminal_value"),
        num_envs=16,
        total_frames=32_000,
        frames_per_batch=800,
        init_random_frames=4_000,
        utd_ratio=0.5,
        eval_every_frames=4_000,  # the deterministic full-horizon Table-1 metric along the curve
        eval_episodes=32,
        checkpoint_every_updates=4_000,
        agent=SACAgentConfig(
            version="v2", fixed_alpha=False, action_prior=UUV_ACTION_PRIOR
        ),
        buffer=BufferConfig(
            kind="bier", capacity=20_000, reward_window=8_000, optimistic_capacity=2_000
        ),
        exploration=ExplorationConfig(kind="none"),
    )


def _uuv_study() -> TrainConfig:
    """The UUV study's runs: ``uuv-quick`` for 240,000 steps with the paper's buffers.

    The paper's B1 (1,000,000, stride 2, trajectory sequences), B2 (10,000, window
    50,000) and CER capacity; evaluation every 16,000 steps (see
    :guide:`docs/design-notes.md#training-config`).
    """
    return dataclasses.replace(
        _uuv_quick(),
        total_frames=240_000,
        eval_every_frames=16_000,
        checkpoint_every_updates=10_000,
        buffer=BufferConfig(kind="bier"),
    )


def _mujoco(task: str, total_frames: int) -> Callable[[], TrainConfig]:
    def preset() -> TrainConfig:
        return TrainConfig(
            task=task,
            total_frames=total_frames,
            frames_per_batch=1_000,
            init_random_frames=10_000,
            eval_every_frames=10_000,
            eval_episodes=10,
            agent=SACAgentConfig.original_sac_v2(),
            exploration=ExplorationConfig(kind="none"),
        )

    preset.__doc__ = (
        f"{task}: the original SAC paper's architecture and hyper-parameters (v2, auto "
        f"temperature), {total_frames:,} steps, 10k random warm-up steps, BIER."
    )
    return preset


PRESETS: dict[str, Callable[[], TrainConfig]] = {
    "uuv-paper": _uuv_paper,
    "uuv-quick": _uuv_quick,
    "uuv-study": _uuv_study,
    "inverted-pendulum": _mujoco("InvertedPendulum-v5", 100_000),
    "inverted-double-pendulum": _mujoco("InvertedDoublePendulum-v5", 200_000),
    "hopper": _mujoco("Hopper-v5", 1_000_000),
    "walker2d": _mujoco("Walker2d-v5", 1_000_000),
    "halfcheetah": _mujoco("HalfCheetah-v5", 1_000_000),
}


def get_preset(name: str) -> TrainConfig:
    """Returns a fresh copy of the named preset (see :data:`PRESETS`)."""
    if name not in PRESETS:
        raise ConfigError(f"preset must be one of {tuple(PRESETS)}, got {name!r}.")
    return PRESETS[name]()


#: ``task.<field>`` on the command line sets a field of the UUV task (``task`` alone:
#: the task).
_ALIASES = {"task": "uuv_task"}
#: What a value of each OmegaConf node type must be, as the error messages say it.
_EXPECTED = {int: "an integer", float: "a number", bool: "a boolean", str: "a string"}


def _schema(config: TrainConfig) -> DictConfig:
    """``config`` as an OmegaConf structured config, every node writable (frozen dataclasses
    such as :class:`BufferConfig` are read-only nodes in OmegaConf; overrides replace them)."""
    schema = OmegaConf.structured(config)
    nodes = [schema]
    while nodes:
        node = nodes.pop()
        OmegaConf.set_readonly(node, False)
        nodes.extend(v for v in node.values() if isinstance(v, DictConfig))
    return schema


def _node(schema: DictConfig, path: str):
    """The OmegaConf node at a dotted ``path`` (``None`` where there is none)."""
    node = schema
    for part in path.split("."):
        if not isinstance(node, DictConfig) or part not in node:
            return None
        node = node._get_node(part)
    return node


def _value(text: str, node) -> Any:
    """``text`` parsed for ``node`` by OmegaConf's grammar (YAML scalars, ``null``, ``[a, b]``).

    A string field takes ``text`` as written (``run_name=1e3`` is ``"1e3"``,
    ``run_name=`` is ``""``). Spellings of the earlier parser stay accepted: ``a,b`` for
    a tuple field, ``none`` for an optional field, an integral float (``2e4``) for an
    integer field and an integer for a number field (``agent.target_entropy=-3``).
    """
    allowed = typing.get_args(node._metadata.ref_type) or (node._metadata.ref_type,)
    if node._is_optional() and text.lower() == "none":
        return None
    if allowed == (str,):
        return text
    if isinstance(node, ListConfig) and not text.startswith("["):
        text = f"[{text}]"
    value = OmegaConf.from_dotlist([f"value={text}"])["value"]
    if isinstance(value, float) and value.is_integer() and int in allowed:
        value = int(value)
    elif type(value) is int and int not in allowed and float in allowed:
        value = float(value)
    return value


def _config_error(
    key: str, text: str, node, err: OmegaConfBaseException
) -> ConfigError:
    """The message of an OmegaConf error, naming the key and what it accepts."""
    if isinstance(err, ConfigKeyError):
        return ConfigError(f"unknown configuration key {key!r}.")
    if isinstance(node, ListConfig):
        item = _EXPECTED.get(node._metadata.element_type)
        expected = item and f"a comma-separated list, each item {item}"
    else:
        expected = _EXPECTED.get(node._metadata.ref_type)
    if expected is None:  # a section, a tuple, a union: OmegaConf's own words
        return ConfigError(f"{key}: {str(err).splitlines()[0]}")
    return ConfigError(f"{key} expects {expected}, got {text!r}.")


def apply_overrides(config: TrainConfig, overrides: list[str]) -> TrainConfig:
    """``config`` with ``key=value`` overrides merged in (OmegaConf structured configs).

    Keys are dotted paths into the nested dataclasses (``buffer.kind=cer``,
    ``agent.lr=1e-3``; ``task.<field>`` is a field of the UUV task, ``task=...`` alone
    names the task). The values are parsed by OmegaConf and checked against each field's
    type; the ranges and choices are checked by :meth:`TrainConfig.validate`. Returns a
    new :class:`TrainConfig` (``config`` is not changed).

    Raises:
        ConfigError: an item without ``=`` (``override ... must look like key=value``),
            an unknown key (``unknown configuration key 'x'``) or a value of the wrong
            type (``seed expects an integer, got 'abc'``).

    Examples:
        >>> cfg = apply_overrides(
        ...     get_preset("uuv-quick"), ["task.success_bonus=500", "total_episodes=10"]
        ... )
        >>> cfg.uuv_task.success_bonus, cfg.task, cfg.total_episodes
        (500.0, 'uuv', 10)
        >>> apply_overrides(cfg, ["seed=1.5"])
        Traceback (most recent call last):
        ...
        torchrl_bier.training.config.ConfigError: seed expects an integer, got '1.5'.
    """
    schema = _schema(config)
    for item in overrides:
        if "=" not in item:
            raise ConfigError(
                f"override {item!r} must look like key=value (e.g. buffer.kind=cer)."
            )
        key, text = (part.strip() for part in item.split("=", 1))
        head, dot, rest = key.partition(".")
        path = f"{_ALIASES.get(head, head)}.{rest}" if dot else key
        node = _node(schema, path)
        if node is None:
            raise ConfigError(f"unknown configuration key {key!r}.")
        try:
            OmegaConf.update(schema, path, _value(text, node), merge=False)
        except OmegaConfBaseException as err:
            raise _config_error(key, text, node, err) from None
        except yaml.YAMLError:
            raise ConfigError(f"{key}: cannot parse the value {text!r}.") from None
    try:
        return OmegaConf.to_object(schema)
    except (
        ValueError
    ) as err:  # a frozen section's own check (UUVTaskConfig.__post_init__)
        raise ConfigError(str(err)) from None
