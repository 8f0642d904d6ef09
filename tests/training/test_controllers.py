"""``named_controllers``: the controllers of ``evaluate`` and ``plot episode`` by label,
assembled without the command line, and two controllers of one label refused."""

import re

import pytest
import torch

from torchrl_bier.envs.baseline import fixed_pid_poles
from torchrl_bier.envs.simulator_pid import SIMULATOR_PID_LABEL
from torchrl_bier.training.config import ConfigError
from torchrl_bier.training.controllers import (
    FIXED_PID_LABELS,
    SMOOTH_PID_LABEL,
    TRAIN_CURRENT_PID_LABEL,
    named_controllers,
)


def test_the_labels_come_in_the_order_of_their_kinds():
    controllers = named_controllers(
        policies=("uuv-bier",),
        fixed_pid_objectives=("full_horizon", "training_return"),
        simulator_pid=True,
    )
    assert list(controllers) == [
        "shipped uuv-bier",
        "PID",
        "PID (tuned on the training return)",
        SIMULATOR_PID_LABEL,
    ]
    for objective, label in FIXED_PID_LABELS.items():
        assert torch.equal(controllers[label], fixed_pid_poles(objective=objective))


def test_the_train_current_pid_comes_after_the_tuned_ones_and_is_its_record():
    controllers = named_controllers(
        fixed_pid_objectives=("full_horizon",),
        train_current_pid=True,
        smooth_pid=True,
        simulator_pid=True,
    )
    assert list(controllers) == [
        "PID",
        TRAIN_CURRENT_PID_LABEL,
        SMOOTH_PID_LABEL,
        SIMULATOR_PID_LABEL,
    ]
    assert torch.equal(
        controllers[TRAIN_CURRENT_PID_LABEL],
        fixed_pid_poles(objective="train_current"),
    )
    assert not torch.equal(controllers[TRAIN_CURRENT_PID_LABEL], controllers["PID"])
    assert list(named_controllers(train_current_pid=True)) == [TRAIN_CURRENT_PID_LABEL]


@pytest.mark.parametrize(
    "kwargs, label",
    [
        ({"policies": ("uuv-bier", "uuv-bier")}, "shipped uuv-bier"),
        ({"fixed_pid_objectives": ("full_horizon", "full_horizon")}, "PID"),
    ],
)
def test_two_controllers_of_one_label_are_refused_naming_it(kwargs, label):
    with pytest.raises(
        ConfigError, match=f"plot episode: two controllers are labelled '{label}'"
    ):
        named_controllers(command="plot episode", **kwargs)


def test_two_checkpoints_of_one_buffer_kind_are_refused(tmp_path):
    from torchrl_bier.training import Trainer, apply_overrides, get_preset

    runs = []
    for seed in (0, 1):
        cfg = apply_overrides(
            get_preset("uuv-quick"),
            [
                f"log_dir={tmp_path}",
                f"seed={seed}",
                "num_envs=1",
                "total_frames=20",
                "frames_per_batch=10",
                "init_random_frames=20",
                "eval_every_frames=0",
                "compile_env=false",
                "progress=false",
            ],
        )
        runs.append(Trainer(cfg).train()["run_dir"])
    assert list(named_controllers(checkpoints=runs[:1])) == ["SAC+BIER"]
    with pytest.raises(
        ConfigError, match=re.escape("two controllers are labelled 'SAC+BIER'")
    ):
        named_controllers(checkpoints=runs)
    with pytest.raises(ConfigError, match="labelled 'mine'"):
        named_controllers(checkpoints=runs, label="mine")


def test_nothing_named_is_refused():
    with pytest.raises(ConfigError, match="evaluate: give at least one --checkpoint"):
        named_controllers()
