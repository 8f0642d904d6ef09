"""Atomic checkpoint files (also when the write fails) and the plotting maths."""

import errno
import os
import tempfile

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
    assert torch.equal(
        load_checkpoint(str(path))["v"], torch.arange(3)
    )  # old file intact
    assert sorted(os.listdir(tmp_path)) == ["ckpt.pt"]  # no temporary left behind


def _previous_checkpoint(tmp_path):
    path = tmp_path / "ckpt.pt"
    save_checkpoint(str(path), {"v": torch.arange(3)})
    return path, path.read_bytes()


def _assert_failed_cleanly(info, path, before, tmp_path, original):
    err = info.value
    assert str(path) in str(err) and "previous checkpoint" in str(err)
    assert err.__cause__ is original  # the original error is kept
    assert err.errno == original.errno
    assert path.read_bytes() == before  # the previous checkpoint is byte-identical
    assert sorted(os.listdir(tmp_path)) == ["ckpt.pt"]  # no temporary file left behind
    assert torch.equal(load_checkpoint(str(path))["v"], torch.arange(3))


def test_disk_full_while_writing_leaves_the_previous_checkpoint(tmp_path, monkeypatch):
    path, before = _previous_checkpoint(tmp_path)
    original = OSError(errno.ENOSPC, "No space left on device")

    def save_half_then_fail(obj, f, *args, **kwargs):
        f.write(b"PK\x03\x04 half a checkpoint")
        raise original

    monkeypatch.setattr(torch, "save", save_half_then_fail)
    with pytest.raises(
        OSError, match="could not write the checkpoint.*No space left on device"
    ) as info:
        save_checkpoint(str(path), {"v": torch.arange(10)})
    _assert_failed_cleanly(info, path, before, tmp_path, original)


def test_disk_full_at_fsync_leaves_the_previous_checkpoint(tmp_path, monkeypatch):
    path, before = _previous_checkpoint(tmp_path)
    original = OSError(errno.ENOSPC, "No space left on device")

    def fail(fd):
        raise original

    monkeypatch.setattr(os, "fsync", fail)
    with pytest.raises(OSError, match="No space left on device") as info:
        save_checkpoint(str(path), {"v": torch.arange(10)})
    _assert_failed_cleanly(info, path, before, tmp_path, original)


def test_failed_rename_leaves_the_previous_checkpoint(tmp_path, monkeypatch):
    path, before = _previous_checkpoint(tmp_path)
    original = OSError(errno.EIO, "Input/output error")

    def fail(src, dst):
        raise original

    monkeypatch.setattr(os, "replace", fail)
    with pytest.raises(OSError, match="Input/output error") as info:
        save_checkpoint(str(path), {"v": torch.arange(10)})
    _assert_failed_cleanly(info, path, before, tmp_path, original)


def test_read_only_folder_leaves_the_previous_checkpoint(tmp_path, monkeypatch):
    path, before = _previous_checkpoint(tmp_path)
    os.chmod(tmp_path, 0o555)
    try:
        probe = tmp_path / "probe"
        try:  # root ignores the mode bits: then the file system's refusal is simulated
            probe.write_bytes(b"")
            probe.unlink()
            original = OSError(errno.EROFS, "Read-only file system")

            def refuse(*args, **kwargs):
                raise original

            monkeypatch.setattr(tempfile, "mkstemp", refuse)
        except PermissionError:
            original = None
        with pytest.raises(OSError, match="could not write the checkpoint") as info:
            save_checkpoint(str(path), {"v": torch.arange(10)})
        if original is None:  # the real refusal of the folder
            original = info.value.__cause__
            assert isinstance(info.value, PermissionError) and isinstance(
                original, PermissionError
            )
        _assert_failed_cleanly(info, path, before, tmp_path, original)
    finally:
        os.chmod(tmp_path, 0o755)


def test_load_missing_checkpoint_names_the_path(tmp_path):
    with pytest.raises(FileNotFoundError, match="no checkpoint"):
        load_checkpoint(str(tmp_path / "missing.pt"))


def test_moving_mean_std_matches_naive_windows():
    rng = np.random.default_rng(0)
    v = rng.normal(size=50)
    mean, std = moving_mean_std(v, window=7)
    for i in range(len(v)):
        w = v[max(0, i - 6) : i + 1]
        assert mean[i] == pytest.approx(w.mean(), abs=1e-12)
        assert std[i] == pytest.approx(w.std(), abs=1e-9)
    with pytest.raises(ValueError, match="window"):
        moving_mean_std(v, window=0)


def test_plot_runs_writes_a_png(tmp_path):
    for seed in range(2):
        d = tmp_path / f"run{seed}" / "logs" / "scalars" / "episode"
        d.mkdir(parents=True)
        (d / "norm_return.csv").write_text(
            "".join(f"{i},{0.5 + 0.01 * i + 0.1 * seed}\n" for i in range(1, 30))
        )
    out = plot_runs(
        {"BIER": [str(tmp_path / "run0"), str(tmp_path / "run1")]},
        str(tmp_path / "c.png"),
        window=5,
        reference={"PID": 0.7},
    )
    with open(out, "rb") as f:
        assert f.read(8) == b"\x89PNG\r\n\x1a\n"
