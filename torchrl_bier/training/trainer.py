"""The training loop shared by every task and every buffer.

``Collector`` -> ``buffer.extend`` -> gradient updates at an update-to-data ratio ->
``SoftUpdate`` (inside :meth:`SACAgent.update`) -> periodic deterministic evaluation ->
atomic checkpoints. A run writes to ``<log_dir>/<run_name>/``: ``checkpoint.pt``,
``best_policy.pt`` (the policy of the best periodic evaluation, with ``keep_best``),
``summary.json``, the CSV logs (TensorBoard on request) and, on resume,
``resumes.jsonl``.

The periodic evaluation runs ``eval_episodes`` deterministic episodes of the training
distribution (``"baseline"``) with the seed ``seed +`` :data:`EVAL_SEED_OFFSET`: not
Table 1's episodes (seed 2023) nor the shipped-policy selection's (seed 777, ``"train"``).
Its score is the task's :attr:`~torchrl_bier.training.tasks.Task.best_metric` (UUV: the
Table-1 normalised return); a strictly better score replaces the best policy. What differs
between the UUV task and a MuJoCo one comes from the task object
(:func:`~torchrl_bier.training.tasks.make_task`).

Examples:
    >>> from torchrl_bier.training import Trainer, get_preset, apply_overrides
    >>> cfg = apply_overrides(get_preset("uuv-quick"), [
    ...     "num_envs=2", "total_frames=200", "frames_per_batch=100",
    ...     "init_random_frames=100", "progress=false", "log_dir=runs_doctest"])
    >>> summary = Trainer(cfg).train()
    done: 200 steps, 50 updates, 0 episodes, ... steps/s overall -> runs_doctest/uuv-bier-seed0
    >>> summary["frames"], summary["updates"]
    (200, 50)
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable
from typing import Any

import torch
from tensordict import TensorDictBase
from torchrl.collectors import Collector
from torchrl.envs.utils import ExplorationType
from torchrl.record.loggers import CSVLogger

from torchrl_bier.agents.collection_policy import TanhNormalCollectionPolicy
from torchrl_bier.agents.parameter_noise import AdaptiveParameterNoise
from torchrl_bier.agents.sac import make_sac_agent
from torchrl_bier.replay_buffers import make_replay_buffer, settings_keywords
from torchrl_bier.trainer_hooks import trainer_hooks
from torchrl_bier.training.checkpoint import (
    BEST_POLICY_NAME,
    CHECKPOINT_NAME,
    global_rng_state,
    load_checkpoint,
    save_checkpoint,
    seed_everything,
    set_global_rng_state,
)
from torchrl_bier.training.config import TrainConfig
from torchrl_bier.training.episodes import EpisodeTracker
from torchrl_bier.training.resume import check_resumable, code_version, record_resume
from torchrl_bier.training.tasks import make_task, make_task_env

#: The periodic evaluation's seed is the run's seed plus this.
EVAL_SEED_OFFSET = 10_000
#: The buffer's sampling generator's seed is the run's seed plus this.
BUFFER_SEED_OFFSET = 1
#: The parameter noise's seed is the run's seed plus this.
NOISE_SEED_OFFSET = 2
#: A collector's environments are seeded with the run's seed plus this (a prime) times
#: the collector batches done before it: a resumed run's new collector meets new episodes.
COLLECTOR_SEED_STRIDE = 7919


class Trainer:
    """Runs one training job described by a :class:`TrainConfig`.

    Builds the env, agent, buffer and (optionally) parameter noise at construction;
    :meth:`train` runs the job.

    Args:
        config: the run's configuration (validated here).
        resume: continue from ``<run dir>/checkpoint.pt`` when it exists.
        on_iteration: optional callback ``f(trainer, batch_index)`` after every batch of
            this call (an exception it raises ends the run as a kill would: without the
            final checkpoint).

    Raises:
        ConfigError: ``config`` fails :meth:`TrainConfig.validate`; on resume,
            :class:`~torchrl_bier.training.resume.ResumeConfigError` when learner keys
            differ from the checkpoint's.
    """

    def __init__(
        self,
        config: TrainConfig,
        *,
        resume: bool = False,
        on_iteration: Callable[[Trainer, int], None] | None = None,
    ) -> None:
        self.config = config.validate()
        self.resume = resume
        #: What differs between tasks (:mod:`torchrl_bier.training.tasks`).
        self.task = make_task(self.config)
        self.on_iteration = on_iteration
        self.run_dir = os.path.join(config.log_dir, config.resolved_run_name())
        self.checkpoint_path = os.path.join(self.run_dir, CHECKPOINT_NAME)
        self.best_policy_path = os.path.join(self.run_dir, BEST_POLICY_NAME)

        seed_everything(self.config.seed)
        self._build_env_and_agent()
        self._build_buffer()
        self._build_noise_and_tracker()
        self._init_counters()
        if resume and os.path.isfile(self.checkpoint_path):
            self._resume()
        self.logger = self._make_loggers()

    # --------------------------------------------------------------- set-up
    def _build_env_and_agent(self) -> None:
        cfg = self.config
        self.env = make_task_env(cfg, seed=cfg.seed)
        self.agent = make_sac_agent(
            observation_spec_or_dim=self.env.observation_spec,
            action_spec=self.env.action_spec,
            config=cfg.agent,
            device=cfg.device,
        )
        self.task.prepare_actor(self.agent.actor)

    def _build_buffer(self) -> None:
        cfg = self.config
        self.buffer_rng = torch.Generator().manual_seed(cfg.seed + BUFFER_SEED_OFFSET)
        self.buffer = make_replay_buffer(
            cfg.buffer.kind,
            capacity=cfg.buffer.capacity,
            batch_size=cfg.agent.batch_size,
            generator=self.buffer_rng,
            **settings_keywords(cfg.buffer.kind, cfg.buffer.settings()),
        )
        #: What the loop tells the buffer (:mod:`torchrl_bier.trainer_hooks`).
        self.buffer_hooks = trainer_hooks(self.buffer)

    def _build_noise_and_tracker(self) -> None:
        cfg = self.config
        self.noise = None
        if cfg.exploration.kind == "param_noise":
            self.noise = AdaptiveParameterNoise(
                self.agent.actor,
                sigma_init=cfg.exploration.sigma_init,
                delta=cfg.exploration.delta,
                alpha=cfg.exploration.alpha,
                seed=cfg.seed + NOISE_SEED_OFFSET,
            )
        self.tracker = EpisodeTracker(
            num_envs=cfg.num_envs, **self.task.tracker_keywords()
        )

    def _init_counters(self) -> None:
        self.frames = 0
        self.updates = 0
        self.iterations = 0
        self.update_credit = 0.0
        self.episodes_since_resample = 0
        self.last_episodes: list[dict[str, float]] = []
        self.last_eval: dict[str, float] = {}
        #: The best periodic evaluation so far: ``score``, ``frames``, ``updates``,
        #: ``metrics`` and the actor's weights (``actor``); None before the first one.
        self.best: dict[str, Any] | None = None
        self.commit = code_version()
        self.commit_at_start = self.commit

    def _resume(self) -> None:
        """Loads the checkpoint (refusing learner changes) and records the resume."""
        state = load_checkpoint(self.checkpoint_path)
        changed = check_resumable(state["config"], self.config)
        self._load(state)
        self.commit_at_start = state.get("commit_at_start")
        record_resume(
            self.run_dir,
            changed=changed,
            frames=self.frames,
            saved_commit=self.commit_at_start,
        )

    # ------------------------------------------------------------------ state
    def state_dict(self) -> dict[str, Any]:
        return {
            "config": self.config.to_dict(),
            "commit_at_start": self.commit_at_start,
            "counters": {
                "frames": self.frames,
                "updates": self.updates,
                "iterations": self.iterations,
                "update_credit": self.update_credit,
                "episodes_since_resample": self.episodes_since_resample,
            },
            "agent": self.agent.state_dict(),
            "buffer": self.buffer.state_dict(),
            "buffer_rng": self.buffer_rng.get_state(),
            "noise": self.noise.state_dict() if self.noise is not None else None,
            "tracker": self.tracker.state_dict(),
            "rng": global_rng_state(),
            "best": self.best,
        }

    def _load(self, state: dict[str, Any]) -> None:
        counters = state["counters"]
        self.frames = int(counters["frames"])
        self.updates = int(counters["updates"])
        self.iterations = int(counters["iterations"])
        self.update_credit = float(counters["update_credit"])
        self.episodes_since_resample = int(counters["episodes_since_resample"])
        self.agent.load_state_dict(state["agent"])
        self.buffer.load_state_dict(state["buffer"])
        self.buffer_rng.set_state(state["buffer_rng"])
        self.buffer.set_rng(self.buffer_rng)
        if self.noise is not None and state["noise"] is not None:
            self.noise.load_state_dict(state["noise"])
        self.tracker.load_state_dict(state["tracker"])
        # Environments restart fresh episodes on resume: the episodes in flight are
        # dropped, and the new collector's trajectory ids start again at 0, so B1's open
        # trajectories end.
        self.tracker.reset()
        self.buffer_hooks.on_episodes_dropped()
        set_global_rng_state(state["rng"])
        # The best policy is the checkpoint's: a best_policy.pt written after the
        # checkpoint (by a run killed before its next one) is replaced or removed.
        self.best = state.get("best")
        if self.best is not None:
            self._write_best()
        elif os.path.isfile(self.best_policy_path):
            os.remove(self.best_policy_path)

    def save(self) -> None:
        save_checkpoint(self.checkpoint_path, self.state_dict())

    # ---------------------------------------------------------------- logging
    def _make_loggers(self):
        os.makedirs(self.run_dir, exist_ok=True)
        with open(os.path.join(self.run_dir, "config.json"), "w") as f:
            json.dump(self.config.to_dict(), f, indent=2)
        loggers = [CSVLogger(exp_name="logs", log_dir=self.run_dir)]
        if self.resume:
            _truncate_csv_logs(
                os.path.join(self.run_dir, "logs", "scalars"),
                self.frames,
                self.tracker.episodes,
            )
        if self.config.tensorboard:
            from torchrl.record.loggers import TensorboardLogger

            loggers.append(
                TensorboardLogger(exp_name="tensorboard", log_dir=self.run_dir)
            )
        return loggers

    def _log(self, name: str, value: float, step: int) -> None:
        for logger in self.logger:
            logger.log_scalar(name, float(value), step=step)

    # ------------------------------------------------------------ evaluation
    def evaluate(self, num_episodes: int | None = None) -> dict[str, float]:
        """Deterministic evaluation of the current policy (no parameter noise)."""
        from torchrl_bier.training.evaluation import evaluate_policy

        return evaluate_policy(
            self.agent.actor,
            self.config,
            num_episodes=num_episodes or self.config.eval_episodes,
            seed=self.config.seed + EVAL_SEED_OFFSET,
        )

    def best_metric(self) -> str:
        """The key of :meth:`evaluate`'s metrics that ranks the evaluations."""
        return self.task.best_metric

    def _keep_best(self, metrics: dict[str, float]) -> None:
        """Keeps the current policy when its evaluation beats the best so far (strictly)."""
        if not self.config.keep_best:
            return
        score = float(metrics[self.best_metric()])
        if self.best is not None and not score > self.best["score"]:
            return
        self.best = {
            "score": score,
            "frames": self.frames,
            "updates": self.updates,
            "metrics": {k: float(v) for k, v in metrics.items()},
            "actor": {
                k: v.detach().clone() for k, v in self.agent.actor.state_dict().items()
            },
        }
        self._write_best()

    def _write_best(self) -> None:
        """Writes ``best_policy.pt`` atomically (temporary file, then rename)."""
        best = self.best
        save_checkpoint(
            self.best_policy_path,
            {
                "config": self.config.to_dict(),
                "actor": best["actor"],
                "metric": self.best_metric(),
                "score": best["score"],
                "frames": best["frames"],
                "updates": best["updates"],
                "metrics": best["metrics"],
                "eval_seed": self.config.seed + EVAL_SEED_OFFSET,
                "eval_episodes": self.config.eval_episodes,
            },
        )

    # ------------------------------------------------------------------- loop
    def _make_collector(self) -> Collector:
        cfg = self.config
        remaining = cfg.total_frames - self.frames
        # The collector acts with a light copy-free view of the actor (same actions,
        # less overhead per step); with parameter noise, of the noise's perturbed copy.
        policy = TanhNormalCollectionPolicy(
            self.noise.policy if self.noise is not None else self.agent.actor
        )
        # On resume the collector is new: seed its environments anew, deterministically.
        self.env.set_seed(cfg.seed + COLLECTOR_SEED_STRIDE * self.iterations)
        return Collector(
            self.env,
            policy,
            frames_per_batch=cfg.frames_per_batch,
            total_frames=remaining,
            init_random_frames=max(0, cfg.init_random_frames - self.frames),
            device=cfg.device,
            exploration_type=ExplorationType.RANDOM,
            auto_register_policy_transforms=False,
        )

    def _episodes_done(self) -> bool:
        """``total_episodes`` reached (checked at collector-batch boundaries)."""
        return 0 < self.config.total_episodes <= self.tracker.episodes

    def train(self) -> dict[str, Any]:
        """Runs (or resumes) the job; returns a summary dict and prints a one-line summary.

        The summary (also ``summary.json``) holds ``run_dir``, ``commit``, ``frames``,
        ``updates``, ``iterations``, ``episodes``, the ``recent_*`` training-episode means
        and the last evaluation's ``eval_*`` metrics.
        """
        if self.frames >= self.config.total_frames or self._episodes_done():
            return self.summary()
        collector = self._make_collector()
        bar = self._make_progress_bar()
        t_start = time.perf_counter()
        frames_at_start = self.frames
        this_call = 0
        try:
            t_prev = time.perf_counter()
            for data in collector:
                # in the collector (env + policy)
                collect_time = time.perf_counter() - t_prev
                n, updates_before, losses = self._iteration(data, collect_time)
                self._evaluate_and_checkpoint(n, updates_before)
                if bar is not None:
                    bar.update(n)
                    bar.set_postfix(self._postfix(losses), refresh=False)
                if self.on_iteration is not None:
                    self.on_iteration(self, this_call)
                this_call += 1
                t_prev = time.perf_counter()
                if self._episodes_done():
                    break
        finally:
            collector.shutdown()
            if bar is not None:
                bar.close()
        return self._finish(time.perf_counter() - t_start, frames_at_start)

    def _make_progress_bar(self):
        """A tqdm bar over the run's frames (``config.progress``), else None."""
        if not self.config.progress:
            return None
        from tqdm.auto import tqdm

        return tqdm(
            total=self.config.total_frames,
            initial=self.frames,
            unit="step",
            desc=self.config.resolved_run_name(),
            dynamic_ncols=True,
        )

    def _iteration(
        self, data: TensorDictBase, collect_time: float
    ) -> tuple[int, int, dict[str, float]]:
        """Stores one collector batch, logs it, explores and learns.

        Returns the batch's frames, the update count before it and its mean losses.
        """
        n = data.numel()
        # as collected ([num_envs, T] or [T]): the buffers see which rows are which step
        self.buffer.extend(data)
        self.frames += n
        self.iterations += 1
        episodes = self.tracker.update(data)
        self._log_episodes(episodes)
        self._explore(data, len(episodes))
        t_updates_start = time.perf_counter()
        updates_before = self.updates
        num_updates, losses = self._do_updates(n)
        update_time = time.perf_counter() - t_updates_start
        self._log_iteration(losses, n, num_updates, collect_time, update_time)
        return n, updates_before, losses

    def _evaluate_and_checkpoint(self, n: int, updates_before: int) -> None:
        """The periodic evaluation and checkpoint, when a batch crosses their period."""
        cfg = self.config
        if _crossed(self.frames - n, self.frames, cfg.eval_every_frames):
            self.last_eval = self.evaluate()
            for k, v in self.last_eval.items():
                self._log(f"eval/{k}", v, self.frames)
            self._keep_best(self.last_eval)
        if _crossed(updates_before, self.updates, cfg.checkpoint_every_updates):
            self.save()

    def _finish(self, elapsed: float, frames_at_start: int) -> dict[str, Any]:
        """The final checkpoint, ``summary.json`` and the printed summary line."""
        self.save()
        summary = self.summary(
            throughput_steps_per_s=(self.frames - frames_at_start) / max(elapsed, 1e-9)
        )
        with open(os.path.join(self.run_dir, "summary.json"), "w") as f:
            json.dump(summary, f, indent=2)
        print(self.summary_line(summary))
        return summary

    def _explore(self, data: TensorDictBase, finished: int) -> None:
        """Adapts and resamples the parameter noise once every ``num_envs`` finished episodes.

        Checked at collector-batch boundaries; d(pi, pi~) is measured on the batch's
        observations (:guide:`docs/design-notes.md#training-trainer`).
        """
        if self.noise is None or self.frames < self.config.init_random_frames:
            return
        self.episodes_since_resample += finished
        if self.episodes_since_resample >= self.config.num_envs:
            obs = data["observation"]
            self.noise.adapt(obs.reshape(-1, obs.shape[-1]))
            self.noise.resample()
            self.episodes_since_resample = 0

    def _earned_updates(self, new_frames: int) -> int:
        """The updates ``new_frames`` new frames earn at the update-to-data ratio."""
        cfg = self.config
        # Only the frames collected after the random warm-up earn updates.
        learning_frames = min(new_frames, self.frames - cfg.init_random_frames)
        if learning_frames <= 0 or len(self.buffer) < cfg.agent.batch_size:
            return 0
        self.update_credit += cfg.utd_ratio * learning_frames
        num = int(self.update_credit)
        self.update_credit -= num
        return num

    def _do_updates(self, new_frames: int) -> tuple[int, dict[str, float]]:
        """Runs the updates ``new_frames`` new frames earn; returns their number and mean
        losses."""
        num = self._earned_updates(new_frames)
        # the buffer learns how many samples follow (CER spreads the new steps over them)
        self.buffer_hooks.on_collected(steps=new_frames, updates=num)
        sums: dict[str, float] = {}
        for _ in range(num):
            # the buffer stores on the CPU; the agent learns on cfg.device
            batch = self.buffer.sample().to(self.config.device)
            info = self.agent.update(batch)
            self.buffer_hooks.on_learned(batch)
            for k, v in info.items():
                sums[k] = sums.get(k, 0.0) + float(v)
        self.updates += num
        return num, ({k: v / num for k, v in sums.items()} if num else {})

    # -------------------------------------------------------------- reporting
    def _log_episodes(self, episodes: list[dict[str, float]]) -> None:
        for ep in episodes:
            step = int(ep["episode"])
            for k, v in ep.items():
                if k != "episode":
                    self._log(f"episode/{k}", v, step)
        if episodes:
            self.last_episodes = (self.last_episodes + episodes)[-100:]

    def _log_iteration(
        self,
        losses: dict[str, float],
        n: int,
        num_updates: int,
        collect_time: float,
        update_time: float,
    ) -> None:
        for k, v in losses.items():
            self._log(f"train/{k}", v, self.frames)
        if num_updates and update_time > 0:
            self._log("train/updates_per_s", num_updates / update_time, self.frames)
        if collect_time > 0:
            self._log("train/env_steps_per_s", n / collect_time, self.frames)
        self._log("train/buffer_size", len(self.buffer), self.frames)
        if self.noise is not None:
            self._log("train/param_noise_sigma", self.noise.sigma, self.frames)

    def _recent(self, key: str) -> float | None:
        vals = [ep[key] for ep in self.last_episodes[-20:] if key in ep]
        return sum(vals) / len(vals) if vals else None

    def _postfix(self, losses: dict[str, float]) -> dict[str, str]:
        post = {"upd": str(self.updates)}
        for key in ("return", "norm_return", "rmse"):
            v = self._recent(key)
            if v is not None:
                post[key] = f"{v:.3g}"
        return post

    def summary(self, **extra) -> dict[str, Any]:
        out = {
            "run_dir": self.run_dir,
            "commit": self.commit,
            "commit_at_start": self.commit_at_start,
            "frames": self.frames,
            "updates": self.updates,
            "iterations": self.iterations,
            "episodes": self.tracker.episodes,
        }
        for key in ("return", "norm_return", "rmse", "success"):
            v = self._recent(key)
            if v is not None:
                out[f"recent_{key}"] = v
        for k, v in self.last_eval.items():
            out[f"eval_{k}"] = v
        if self.best is not None:
            out["best_eval_frames"] = self.best["frames"]
            for k, v in self.best["metrics"].items():
                out[f"best_eval_{k}"] = v
        out.update(extra)
        return out

    @staticmethod
    def summary_line(s: dict[str, Any]) -> str:
        parts = [
            f"{s['frames']} steps",
            f"{s['updates']} updates",
            f"{s['episodes']} episodes",
        ]
        for key, label in (
            ("recent_return", "return"),
            ("recent_norm_return", "norm. return"),
            ("recent_rmse", "RMSE"),
        ):
            if key in s:
                parts.append(f"{label} {s[key]:.3f}")
        if "throughput_steps_per_s" in s:
            parts.append(f"{s['throughput_steps_per_s']:.0f} steps/s overall")
        return "done: " + ", ".join(parts) + f" -> {s['run_dir']}"


def _crossed(before: int, after: int, period: int) -> bool:
    """True when a multiple of ``period`` lies in ``(before, after]`` (``period`` 0: never)."""
    return period > 0 and after // period > before // period


def _truncate_csv_logs(folder: str, frames: int, episodes: int) -> None:
    """Drops the CSV rows written after the checkpoint a run resumes from."""
    if not os.path.isdir(folder):
        return
    for root, _, files in os.walk(folder):
        for name in files:
            if not name.endswith(".csv"):
                continue
            path = os.path.join(root, name)
            limit = (
                episodes
                if os.path.relpath(path, folder).startswith("episode")
                else frames
            )
            with open(path) as f:
                rows = [r for r in f if r.strip() and float(r.split(",")[0]) <= limit]
            with open(path, "w") as f:
                f.writelines(rows)
