"""The numbers behind BIER and CER, in one place.

Every default used by :mod:`torchrl_bier.storages`, :mod:`torchrl_bier.samplers`,
:mod:`torchrl_bier.writers` and :mod:`torchrl_bier.replay_buffers` is read from
:data:`BIER_SETTINGS` (BIER's storage and sampler settings, :class:`BIERSettings`) or
:data:`BIER_DEFAULTS` (capacities, batch size, the baselines). The source of each number
is given beside it (Chaffre et al., IEEE Access 2023, section IV, "paper"; Wang & Ross
2019, "ERE"; "reading": the package's reading, docs/paper.md#1-bier-two-memories).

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

    Each field is a ``buffer.<field>`` of the training configuration; the storage takes
    :data:`STORAGE_FIELDS`, the sampler :data:`SAMPLER_FIELDS` (sources of the readings:
    docs/design-notes.md#storages-defaults).

    Attributes:
        optimistic_capacity: B2 capacity, FIFO (paper: 10,000).
        stride: B1 keeps one transition out of ``stride`` per trajectory (paper: 2).
        reward_window: B2's running-mean window in rewards (paper: 50,000).
        reward_tie_rtol: relative distance to the running mean that counts as equal.
        nonfinite_rewards: ``"raise"`` or ``"drop"`` for NaN / inf rewards.
        optimistic_fraction: share of a mini-batch drawn from B2 (reading: half).
        recency: B1's rule (``"sequences"``: the paper's "incomplete sequences").
        sequence_length: longest run of the ``"sequences"`` rule (reading: 16).
        sequence_weighting, sequence_window: a run's newest row by age,
            ``"exponential"`` (``exponential_half_life``) or ``"window"`` (uniform over
            the ``sequence_window`` newest rows).
        ere_eta, ere_c_min, ere_horizon: ERE's c_k = N eta^(k horizon / K) (0.996, 5000,
            1000).
        exponential_half_life: age (B1 rows) at which the exponential weights halve.
        slice_len, slice_window: run length and recent-row window of ``"slices"``.
        shuffle: return a batch's rows in random order.

    Examples:
        >>> from torchrl_bier.storages.defaults import BIER_SETTINGS
        >>> BIER_SETTINGS.recency, BIER_SETTINGS.sequence_length, BIER_SETTINGS.stride
        ('sequences', 16, 2)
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


#: The :class:`BIERSettings` fields that the storage takes (the others are the
#: sampler's).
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
        per_priority_key: TensorDict key holding the PER priority (TorchRL:
            ``"td_error"``).
    """

    sequential_capacity: int = 1_000_000
    batch_size: int = 256
    cer_capacity: int = 1_000_000
    per_alpha: float = 0.6
    per_beta: float = 0.4
    per_priority_key: str = "td_error"


#: The single instance every module reads these defaults from.
BIER_DEFAULTS = BIERDefaults()
