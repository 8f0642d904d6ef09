"""Atomic checkpoint files and the plotting maths."""
import os

import numpy as np
import pytest
import torch

from torchrl_bier.training.checkpoint import load_checkpoint, save_checkpoint
from torchrl_bier.training.plots import moving_mean_std, plot_runs


def test_checkpoint_is_atomic_when_serialisation_fails(tmp_path):
    path = tmp_path / "ckpt.pt"
    save_checkpoint(str(path), {"v": torch.arange(3)})

    class Unpicklable:
        def __reduce__(self):
            raise RuntimeError("boom")

    with pytest.raises(RuntimeError, match="boom"):
        save_checkpoint(str(path), {"v": Unpicklable()})
    assert torch.equal(load_checkpoint(str(path))["v"], torch.arange(3))  # old file intact
    assert sorted(os.listdir(tmp_path)) == ["ckpt.pt"]  # no temporary left behind


def test_load_missing_checkpoint_names_the_path(tmp_path):
    with pytest.raises(FileNotFoundError, match="no checkpoint"):
        load_checkpoint(str(tmp_path / "missing.pt"))


def test_moving_mean_std_matches_naive_windows():
    rng = np.random.default_rng(0)
    v = rng.normal(size=50)
    mean, std = moving_mean_std(v, window=7)
    for i in range(len(v)):
        w = v[max(0, i - 6): i + 1]
        assert mean[i] == pytest.approx(w.mean(), abs=1e-12)
        assert std[i] == pytest.approx(w.std(), abs=1e-9)
    with pytest.raises(ValueError, match="window"):
        moving_mean_std(v, window=0)


def test_plot_runs_writes_a_png(tmp_path):
    for seed in range(2):
        d = tmp_path / f"run{seed}" / "logs" / "scalars" / "episode"
        d.mkdir(parents=True)
        (d / "norm_return.csv").write_text("".join(f"{i},{0.5 + 0.01 * i + 0.1 * seed}\n" for i in range(1, 30)))
    out = plot_runs({"BIER": [str(tmp_path / "run0"), str(tmp_path / "run1")]}, str(tmp_path / "c.png"),
                    window=5, reference={"PID": 0.7})
    with open(out, "rb") as f:
        assert f.read(8) == b"\x89PNG\r\n\x1a\n"
