"""The numbers behind BIER and CER, in one place.

Every default used by :mod:`torchrl_bier.storages`, :mod:`torchrl_bier.samplers`,
:mod:`torchrl_bier.writers` and :mod:`torchrl_bier.replay_buffers` is read from
:data:`BIER_SETTINGS` (BIER's storage and sampler settings, :class:`BIERSettings`) or
:data:`BIER_DEFAULTS` (capacities, batch size, the baselines). The source of each number is given beside it
(Chaffre et al., IEEE Access 2023, section IV, "paper"; Wang & Ross 2019, "ERE";
``shared/reference/paper-spec.md``, "reading").

Examples:
    >>> from torchrl_bier.storages.defaults import BIER_DEFAULTS, BIER_SETTINGS
    >>> BIER_DEFAULTS.sequential_capacity, BIER_SETTINGS.optimistic_capacity
    (1000000, 10000)
    >>> BIER_SETTINGS.stride, BIER_SETTINGS.reward_window
    (2, 50000)
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = [
    "BIERSettings",
    "BIER_SETTINGS",
    "STORAGE_FIELDS",
    "SAMPLER_FIELDS",
    "BIERDefaults",
    "BIER_DEFAULTS",
    "REWARD_KEY",
    "TRAJ_ID_KEY",
    "DONE_KEY",
    "IS_INIT_KEY",
]

#: The reward the optimistic memory compares against its running mean (TorchRL's name).
REWARD_KEY = ("next", "reward")
#: The collector's trajectory ids, used to count the stride phase per trajectory.
TRAJ_ID_KEY = ("collector", "traj_ids")
#: End of a trajectory: the next row of the same environment starts a new one.
DONE_KEY = ("next", "done")
#: Start of a trajectory (written by ``InitTracker``), when present.
IS_INIT_KEY = "is_init"


@dataclass(frozen=True)
class BIERSettings:
    """Every setting of BIER's storage and sampler, with its default and its source.

    Declared once: :class:`~torchrl_bier.storages.BIERStorage` and
    :class:`~torchrl_bier.samplers.BIERSampler` take these defaults,
    :class:`~torchrl_bier.replay_buffers.BIERReplayBuffer` takes the settings (or any of their
    fields as keyword arguments), and the training configuration's ``buffer`` section *is* a
    ``BIERSettings`` (plus the buffer kind and capacity), so every field is reachable from
    ``torchrl-bier train buffer.<field>=...``. Adding a setting means adding it here and to the
    storage or sampler that uses it (listed in :data:`STORAGE_FIELDS` or :data:`SAMPLER_FIELDS`).

    Attributes:
        optimistic_capacity: B2 capacity, FIFO (paper: 10,000).
        stride: B1 keeps one transition out of ``stride`` of each trajectory (paper: 2).
        reward_window: B2 compares a reward with the mean of the previous
            ``reward_window`` rewards (paper: 50,000).
        reward_tie_rtol: a reward within this relative distance of the running mean
            counts as equal to it (floating-point rounding of the running sum; reading).
        nonfinite_rewards: ``"raise"`` or ``"drop"`` for NaN / inf rewards (reading: refuse).
        optimistic_fraction: share of a mini-batch drawn from B2 (reading: half).
        recency: B1's rule (``"sequences"``, runs of successive stored rows of one
            trajectory: the paper's "incomplete sequences"; see :class:`~torchrl_bier.samplers.BIERSampler`).
        sequence_length: longest run of the ``"sequences"`` rule (reading: 16, chosen by the
            UUV ablation of ``experiments/study.py --study uuv-b1-ablation``: over 3 seeds the
            highest evaluation AUC of every B1 rule and the highest final evaluation of the three
            lengths, 4 / 8 / 16; the differences are within the seeds' spread, see
            ``docs/REPRODUCTION.md``. With the stride of 2 a run spans 32 steps, 1.6 s of the UUV
            task, and a half-batch of 128 rows holds 8 runs).
        sequence_weighting: how the ``"sequences"`` rule weights the age of a run's newest row:
            ``"exponential"`` (by ``exponential_half_life``; reading: "recent ... sampled with
            the highest priority") or ``"window"`` (uniform over ``sequence_window`` rows).
        sequence_window: the ``"window"`` weighting's number of newest rows (reading: 100,000).
        ere_eta: ERE's decay per 1000 updates (ERE: 0.996).
        ere_c_min: ERE's smallest window (ERE: 5000).
        ere_horizon: exponent scale of ERE, c_k = N eta^(k horizon / K) (ERE: 1000).
        exponential_half_life: age (in B1 rows) at which the exponential weights halve
            (reading: one reward window, 50,000).
        slice_len: length of the contiguous runs of the ``"slices"`` rule.
        slice_window: the ``"slices"`` rule draws its runs from the most recent rows
            (reading: 100,000, ten times B2's capacity).
        shuffle: the sampler returns the rows of a batch in a random order (SAC v1's stock
            loss splits a batch between its Q networks).

    Examples:
        >>> from torchrl_bier.storages.defaults import BIER_SETTINGS
        >>> BIER_SETTINGS.recency, BIER_SETTINGS.sequence_length
        ('sequences', 16)
        >>> sorted(BIER_SETTINGS.storage_kwargs())
        ['nonfinite_rewards', 'optimistic_capacity', 'reward_tie_rtol', 'reward_window', 'stride']
    """

    optimistic_capacity: int = 10_000
    stride: int = 2
    reward_window: int = 50_000
    reward_tie_rtol: float = 1e-9
    nonfinite_rewards: str = "raise"
    optimistic_fraction: float = 0.5
    recency: str = "sequences"
    sequence_length: int = 16
    sequence_weighting: str = "exponential"
    sequence_window: int = 100_000
    ere_eta: float = 0.996
    ere_c_min: int = 5_000
    ere_horizon: float = 1_000.0
    exponential_half_life: float = 50_000.0
    slice_len: int = 8
    slice_window: int = 100_000
    shuffle: bool = True

    def storage_kwargs(self) -> dict:
        """The settings :class:`~torchrl_bier.storages.BIERStorage` takes."""
        return {name: getattr(self, name) for name in STORAGE_FIELDS}

    def sampler_kwargs(self) -> dict:
        """The settings :class:`~torchrl_bier.samplers.BIERSampler` takes."""
        return {name: getattr(self, name) for name in SAMPLER_FIELDS}


#: The :class:`BIERSettings` fields that the storage takes (the others are the sampler's).
STORAGE_FIELDS = (
    "optimistic_capacity",
    "stride",
    "reward_window",
    "reward_tie_rtol",
    "nonfinite_rewards",
)
#: The :class:`BIERSettings` fields that the sampler takes.
SAMPLER_FIELDS = tuple(
    f for f in BIERSettings.__dataclass_fields__ if f not in STORAGE_FIELDS
)

#: The paper's BIER settings (readings where it is silent).
BIER_SETTINGS = BIERSettings()


@dataclass(frozen=True)
class BIERDefaults:
    """The other defaults of the replay buffers (BIER's capacity, the batch, the baselines).

    Attributes:
        sequential_capacity: B1 capacity (paper: 1,000,000).
        batch_size: the agent's mini-batch (paper: 256).
        cer_capacity: capacity of the CER and uniform baselines (paper: 1,000,000).
        per_alpha: PrioritizedSampler alpha of the PER baseline (Schaul et al.: 0.6).
        per_beta: PrioritizedSampler beta of the PER baseline (Schaul et al.: 0.4).
        per_priority_key: TensorDict key holding the PER priority (TorchRL: ``"td_error"``).
    """

    sequential_capacity: int = 1_000_000
    batch_size: int = 256
    cer_capacity: int = 1_000_000
    per_alpha: float = 0.6
    per_beta: float = 0.4
    per_priority_key: str = "td_error"


#: The single instance every module reads these defaults from.
BIER_DEFAULTS = BIERDefaults()
