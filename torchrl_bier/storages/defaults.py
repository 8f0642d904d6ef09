"""The numbers behind BIER and CER, in one place: :data:`BIER_SETTINGS` and
:data:`BIER_DEFAULTS`, each number's source beside it
(:guide:`docs/design-notes.md#storages-defaults`).

Examples:
    >>> from torchrl_bier.storages.defaults import BIER_DEFAULTS, BIER_SETTINGS
    >>> BIER_DEFAULTS.sequential_capacity, BIER_SETTINGS.optimistic_capacity
    (1000000, 10000)
    >>> BIER_SETTINGS.stride, BIER_SETTINGS.reward_window
    (2, 50000)
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from typing import Any

from torchrl_bier.checks import check_bool, check_choice, check_int, check_number

__all__ = [
    "BIERSettings",
    "StorageSettings",
    "SamplerSettings",
    "RECENCY_RULES",
    "SEQUENCE_WEIGHTINGS",
    "NONFINITE_REWARDS",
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


#: B2's answers to a NaN / inf reward (``StorageSettings.nonfinite_rewards``).
NONFINITE_REWARDS = ("raise", "drop")
#: The recency rules of B1 (``SamplerSettings.recency``).
RECENCY_RULES = ("sequences", "ere", "exponential", "slices", "uniform")
#: How the ``"sequences"`` rule weights the age of each run's newest row.
SEQUENCE_WEIGHTINGS = ("exponential", "window")


@dataclass(frozen=True)
class StorageSettings:
    """The settings of BIER's storage (its admission rules), each declared once here.

    Attributes:
        optimistic_capacity: B2 capacity, FIFO (paper: 10,000).
        stride: B1 keeps one transition out of ``stride`` per trajectory, from its
            first (paper: 2).
        reward_window: B2 admits a reward ``>=`` the mean of the stream's previous
            ``reward_window`` rewards (paper: 50,000).
        reward_tie_rtol: relative distance to the running mean that counts as equal
            (admitted), in ``[0, 1e-3)``.
        nonfinite_rewards: ``"raise"`` (``ValueError``, nothing stored) or ``"drop"``
            for NaN / inf rewards (:guide:`docs/design-notes.md#storages-bier`).

    Examples:
        >>> from torchrl_bier.storages.defaults import StorageSettings
        >>> StorageSettings(stride=3).checked().stride
        3
    """

    optimistic_capacity: int = 10_000
    stride: int = 2
    reward_window: int = 50_000
    reward_tie_rtol: float = 1e-9
    nonfinite_rewards: str = "raise"

    def checked(self) -> StorageSettings:
        """These settings as a :class:`StorageSettings`, every field checked.

        Raises:
            TypeError, ValueError: a field of the wrong type or out of range (the
                message starts with its name).
        """
        return StorageSettings(
            nonfinite_rewards=check_choice(
                "nonfinite_rewards", self.nonfinite_rewards, NONFINITE_REWARDS
            ),
            optimistic_capacity=check_int(
                "optimistic_capacity", self.optimistic_capacity, minimum=1
            ),
            stride=check_int("stride", self.stride, minimum=1),
            reward_window=check_int("reward_window", self.reward_window, minimum=1),
            reward_tie_rtol=check_number(
                "reward_tie_rtol",
                self.reward_tie_rtol,
                low=0.0,
                high=1e-3,
                high_open=True,
            ),
        )


@dataclass(frozen=True)
class SamplerSettings:
    """The settings of BIER's sampler (its mini-batch), each declared once here.

    Attributes:
        optimistic_fraction: share of a mini-batch drawn from B2, in ``[0, 1]``
            (reading: half).
        recency: B1's rule, one of :data:`RECENCY_RULES` (``"sequences"``: the paper's
            "incomplete sequences"; :guide:`docs/design-notes.md#samplers-bier`).
        sequence_length: longest run of the ``"sequences"`` rule (reading: 16).
        sequence_weighting: a run's newest row by age, ``"exponential"``
            (``exponential_half_life``) or ``"window"`` (uniform over the
            ``sequence_window`` newest rows).
        sequence_window: rows of the ``"window"`` weighting.
        ere_eta, ere_c_min, ere_horizon: ERE's ``c_k = N eta^(k horizon / K)``: eta in
            ``(0, 1]``, smallest window, exponent scale (0.996, 5000, 1000).
        exponential_half_life: age (B1 rows) at which the exponential weights halve.
        slice_len, slice_window: run length and recent-row window of ``"slices"``.
        shuffle: return a batch's rows in random order.

    Examples:
        >>> from torchrl_bier.storages.defaults import SamplerSettings
        >>> SamplerSettings(recency="ere").checked().recency
        'ere'
    """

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

    def checked(self) -> SamplerSettings:
        """These settings as a :class:`SamplerSettings`, every field checked.

        Raises:
            TypeError, ValueError: a field of the wrong type or out of range (the
                message starts with its name).
        """
        number, integer = check_number, check_int
        return SamplerSettings(
            recency=check_choice("recency", self.recency, RECENCY_RULES),
            optimistic_fraction=number(
                "optimistic_fraction", self.optimistic_fraction, low=0.0, high=1.0
            ),
            sequence_length=integer("sequence_length", self.sequence_length, minimum=1),
            sequence_weighting=check_choice(
                "sequence_weighting", self.sequence_weighting, SEQUENCE_WEIGHTINGS
            ),
            sequence_window=integer("sequence_window", self.sequence_window, minimum=1),
            ere_eta=number("ere_eta", self.ere_eta, low=0.0, high=1.0, low_open=True),
            ere_c_min=integer("ere_c_min", self.ere_c_min, minimum=1),
            ere_horizon=number("ere_horizon", self.ere_horizon, low=0.0),
            exponential_half_life=number(
                "exponential_half_life",
                self.exponential_half_life,
                low=0.0,
                low_open=True,
            ),
            slice_len=integer("slice_len", self.slice_len, minimum=1),
            slice_window=integer("slice_window", self.slice_window, minimum=1),
            shuffle=check_bool("shuffle", self.shuffle),
        )


@dataclass(frozen=True)
class BIERSettings(SamplerSettings, StorageSettings):
    """Every setting of BIER: the storage's (:class:`StorageSettings`) and the sampler's
    (:class:`SamplerSettings`), fields described there.

    Each field is a ``buffer.<field>`` of the training configuration (sources of the
    readings: :guide:`docs/design-notes.md#storages-defaults`).

    Examples:
        >>> from torchrl_bier.storages.defaults import BIER_SETTINGS
        >>> BIER_SETTINGS.recency, BIER_SETTINGS.sequence_length, BIER_SETTINGS.stride
        ('sequences', 16, 2)
        >>> BIER_SETTINGS.storage.stride, BIER_SETTINGS.sampler.recency
        (2, 'sequences')
    """

    @property
    def storage(self) -> StorageSettings:
        """The part :class:`~torchrl_bier.storages.BIERStorage` takes."""
        return _part(StorageSettings, self)

    @property
    def sampler(self) -> SamplerSettings:
        """The part :class:`~torchrl_bier.samplers.BIERSampler` takes."""
        return _part(SamplerSettings, self)

    def storage_kwargs(self) -> dict:
        """The storage's settings as keywords (:data:`STORAGE_FIELDS`)."""
        return {name: getattr(self, name) for name in STORAGE_FIELDS}

    def sampler_kwargs(self) -> dict:
        """The sampler's settings as keywords (:data:`SAMPLER_FIELDS`)."""
        return {name: getattr(self, name) for name in SAMPLER_FIELDS}


def _part(cls, settings):
    """The ``cls`` fields of ``settings`` as a ``cls`` (``settings`` itself when it is one)."""
    if type(settings) is cls:
        return settings
    return cls(**{f.name: getattr(settings, f.name) for f in fields(cls)})


def settings_from(cls, settings, overrides: dict[str, Any], *, owner: str):
    """``settings`` (a ``cls`` or a :class:`BIERSettings`; ``None``: the defaults) with
    ``overrides`` (field names of ``cls``) applied, as a checked ``cls``; ``owner`` names
    the constructor in the messages.

    Raises:
        TypeError: ``settings`` of another type, or an override that is no field.
        ValueError: a field out of range.
    """
    if settings is None:
        settings = cls()
    elif not isinstance(settings, cls):
        raise TypeError(
            f"settings must be a {cls.__name__}, got {type(settings).__name__}."
        )
    unknown = sorted(set(overrides) - {f.name for f in fields(cls)})
    if unknown:
        raise TypeError(
            f"{owner} got unexpected keyword argument(s) {unknown}; its settings are "
            f"the {cls.__name__} fields {[f.name for f in fields(cls)]}."
        )
    part = _part(cls, settings)
    return (replace(part, **overrides) if overrides else part).checked()


#: The :class:`BIERSettings` fields that the storage takes.
STORAGE_FIELDS = tuple(f.name for f in fields(StorageSettings))
#: The :class:`BIERSettings` fields that the sampler takes.
SAMPLER_FIELDS = tuple(f.name for f in fields(SamplerSettings))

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
