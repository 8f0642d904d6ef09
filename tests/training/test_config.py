"""Configuration presets, command-line overrides and validation."""

import pytest

from torchrl_bier.training.config import (
    PRESETS,
    TrainConfig,
    apply_overrides,
    get_preset,
)


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_every_preset_validates_and_round_trips(name):
    cfg = get_preset(name).validate()
    again = TrainConfig.from_dict(cfg.to_dict())
    assert again == cfg


def test_presets_are_fresh_copies():
    a = get_preset("uuv-quick")
    a.agent.lr = 1.0
    assert get_preset("uuv-quick").agent.lr != 1.0


# a valid non-default value of every BIER setting, and where the built buffer holds it
_NON_DEFAULT = {
    "optimistic_capacity": "123",
    "stride": "3",
    "reward_window": "77",
    "reward_tie_rtol": "1e-6",
    "nonfinite_rewards": "drop",
    "optimistic_fraction": "0.25",
    "recency": "ere",
    "sequence_length": "5",
    "sequence_weighting": "window",
    "sequence_window": "999",
    "ere_eta": "0.99",
    "ere_c_min": "17",
    "ere_horizon": "500",
    "exponential_half_life": "33",
    "slice_len": "3",
    "slice_window": "444",
    "shuffle": "false",
}


def test_every_bier_setting_is_reachable_from_the_command_line(tmp_path):
    import dataclasses

    from torchrl_bier.storages.defaults import (
        SAMPLER_FIELDS,
        STORAGE_FIELDS,
        BIERSettings,
    )
    from torchrl_bier.training import Trainer

    fields = [f.name for f in dataclasses.fields(BIERSettings)]
    assert sorted(fields) == sorted(
        _NON_DEFAULT
    )  # a new setting must be added here too
    assert sorted(STORAGE_FIELDS + SAMPLER_FIELDS) == sorted(fields)
    cfg = apply_overrides(
        get_preset("uuv-quick"),
        [f"buffer.{k}={v}" for k, v in _NON_DEFAULT.items()]
        + [
            "num_envs=1",
            "buffer.capacity=1000",
            "agent.batch_size=16",
            "agent.num_cells=8,8",
            "progress=false",
            f"log_dir={tmp_path}",
        ],
    )
    trainer = Trainer(cfg)
    for name in fields:
        holder = (
            trainer.buffer.storage if name in STORAGE_FIELDS else trainer.buffer.sampler
        )
        default = getattr(BIERSettings(), name)
        assert getattr(holder, name) == getattr(cfg.buffer, name) != default, name


def test_paper_preset_matches_the_paper():
    cfg = get_preset("uuv-paper")
    assert cfg.total_frames == 3000 * 500
    assert cfg.buffer.capacity == 1_000_000 and cfg.buffer.optimistic_capacity == 10_000
    assert cfg.buffer.reward_window == 50_000 and cfg.buffer.stride == 2
    assert cfg.agent.batch_size == 256
    assert cfg.exploration.kind == "param_noise"
    assert (
        cfg.exploration.sigma_init,
        cfg.exploration.delta,
        cfg.exploration.alpha,
    ) == (0.6, 0.1, 1.01)
    assert cfg.agent.version == "v1" and cfg.agent.fixed_alpha


def test_overrides_convert_types():
    cfg = apply_overrides(
        get_preset("uuv-quick"),
        [
            "buffer.kind=cer",
            "seed=7",
            "total_frames=1e4",
            "utd_ratio=0.5",
            "tensorboard=true",
            "agent.lr=1e-3",
            "agent.num_cells=64,64",
        ],
    )
    assert cfg.buffer.kind == "cer" and cfg.seed == 7 and cfg.total_frames == 10_000
    assert cfg.utd_ratio == 0.5 and cfg.tensorboard is True
    assert cfg.agent.lr == 1e-3 and cfg.agent.num_cells == (64, 64)


@pytest.mark.parametrize(
    "override, match",
    [
        ("nonsense=1", "unknown configuration key"),
        ("buffer.nonsense=1", "unknown configuration key"),
        ("seed=abc", "seed expects an integer"),
        ("seed=1.5", "seed expects an integer"),
        ("tensorboard=maybe", "tensorboard expects a boolean"),
        ("noequals", "key=value"),
    ],
)
def test_bad_overrides_raise(override, match):
    with pytest.raises(ValueError, match=match):
        apply_overrides(get_preset("uuv-quick"), [override])


@pytest.mark.parametrize(
    "override, match",
    [
        ("task=Pong-v5", "task must be one of"),
        ("buffer.kind=fancy", "buffer.kind must be one of"),
        ("num_envs=0", "num_envs must be an integer >= 1"),
        ("frames_per_batch=801", "multiple of num_envs"),
        ("utd_ratio=0", "utd_ratio must be > 0"),
        (
            "buffer.optimistic_fraction=1.5",
            r"buffer.optimistic_fraction must be in \[0.0, 1.0\]",
        ),
        ("exploration.alpha=0.9", "exploration.alpha must be > 1"),
        ("scenario=s9", "scenario must be one of"),
        ("buffer.capacity=100", "must not exceed buffer.capacity"),
    ],
)
def test_bad_configuration_is_rejected_with_the_field_name(override, match):
    cfg = apply_overrides(get_preset("uuv-quick"), [override])
    with pytest.raises(ValueError, match=match):
        cfg.validate()
