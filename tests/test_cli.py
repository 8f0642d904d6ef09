"""The console script's error contract: bad input exits 2 with the message, a bug shows
its traceback."""

import pytest

from torchrl_bier import cli
from torchrl_bier.training.config import ConfigError


@pytest.mark.parametrize(
    "argv, words",
    [
        (["train", "--preset", "uuv-quick", "seed=abc"], "seed expects an integer"),
        (["train", "--preset", "uuv-quick", "nonsense=1"], "unknown configuration key"),
        (
            ["train", "--preset", "uuv-quick", "buffer.kind=nope"],
            "buffer.kind must be one of",
        ),
        (
            ["evaluate", "--checkpoint", "/nonexistent/checkpoint.pt"],
            "no checkpoint at",
        ),
        (["evaluate", "--policy", "no-such-policy"], "no shipped policy"),
        (["evaluate", "--fixed-pid", "--scenarios", "s9"], "--scenarios must be"),
        (["evaluate"], "give at least one"),
        (["plot", "--run", "/nonexistent/run"], "plot: run"),
    ],
)
def test_user_errors_exit_2_with_the_message(argv, words, capsys):
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert words in err and "Traceback" not in err


def test_any_other_error_propagates_with_its_traceback(monkeypatch):
    def bug(args):
        raise ValueError("a bug, not a user error")

    monkeypatch.setattr(cli, "_cmd_train", bug)
    with pytest.raises(ValueError, match="a bug"):
        cli.main(["train", "--preset", "uuv-quick"])


def test_config_error_is_the_one_user_error_type():
    from torchrl_bier.training.checkpoint import CheckpointError
    from torchrl_bier.training.resume import ResumeConfigError

    assert issubclass(ResumeConfigError, ConfigError)
    assert issubclass(ConfigError, ValueError)  # callers catching ValueError still do
    assert not issubclass(CheckpointError, ConfigError)
