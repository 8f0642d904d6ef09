"""The console script's error contract: a bad argument is refused where it is parsed (one
line naming it, exit 2), bad input met later exits 2 with the message, a bug shows its
traceback; and the compact table ``evaluate`` prints."""

import argparse

import pytest

from torchrl_bier import cli
from torchrl_bier.training.config import ConfigError
from torchrl_bier.training.evaluation import TERMINAL_WIDTH


@pytest.mark.parametrize(
    "argv, words",
    [
        (["train", "--preset", "uuv-quick", "seed=abc"], "seed expects an integer"),
        (["train", "--preset", "uuv-quick", "nonsense=1"], "unknown configuration key"),
        (
            ["train", "--preset", "uuv-quick", "buffer.kind=nope"],
            "buffer.kind must be one of",
        ),
        (["evaluate"], "give at least one"),
        (["plot", "episode"], "give at least one --checkpoint"),
        (["plot", "episode", "--fixed-pid", "--index", "1"], "--index must be"),
        (
            ["evaluate", "--policy", "uuv-bier", "--policy", "uuv-bier"],
            "two controllers are labelled 'shipped uuv-bier'",
        ),
    ],
)
def test_user_errors_exit_2_with_the_message(argv, words, capsys):
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert words in err and "Traceback" not in err


#: A bad value for every argument of every sub-command, ``{(command, dest): argv}``
#: (``command`` None: the top-level parser). A new argument without an entry here fails
#: :func:`test_every_argument_of_every_subcommand_is_checked_where_it_is_parsed`.
BAD = {
    (None, "threads"): ["--threads", "0", "train"],
    (None, "command"): ["nope"],
    ("train", "preset"): ["train", "--preset", "nope"],
    ("train", "resume"): ["train", "--resume=yes"],
    ("train", "overrides"): ["train", "seed"],
    ("evaluate", "checkpoint"): ["evaluate", "--checkpoint", "/nonexistent/ckpt.pt"],
    ("evaluate", "which"): ["evaluate", "--fixed-pid", "--which", "first"],
    ("evaluate", "label"): ["evaluate", "--fixed-pid", "--label", " "],
    ("evaluate", "policy"): ["evaluate", "--policy", "no-such-policy"],
    ("evaluate", "fixed_pid"): ["evaluate", "--fixed-pid=1"],
    ("evaluate", "fixed_pid_objective"): [
        "evaluate",
        "--fixed-pid",
        "--fixed-pid-objective",
        "best",
    ],
    ("evaluate", "simulator_pid"): ["evaluate", "--simulator-pid=1"],
    ("evaluate", "smooth_pid"): ["evaluate", "--smooth-pid=1"],
    ("evaluate", "train_current_pid"): ["evaluate", "--train-current-pid=1"],
    ("evaluate", "scenarios"): ["evaluate", "--fixed-pid", "--scenarios", "s9"],
    ("evaluate", "episodes"): ["evaluate", "--policy", "uuv-bier", "--episodes", "0"],
    ("evaluate", "seed"): ["evaluate", "--fixed-pid", "--seed", "-1"],
    ("evaluate", "terminate_on_success"): ["evaluate", "--terminate-on-success=no"],
    ("evaluate", "out"): ["evaluate", "--fixed-pid", "--out", "pyproject.toml"],
    ("plot", "plot_command"): ["plot"],
    ("plot curves", "run"): ["plot", "curves", "--run", "/nonexistent/run"],
    ("plot curves", "metric"): ["plot", "curves", "--run", ".", "--metric", "a//b"],
    ("plot curves", "eval_metric"): ["plot", "curves", "--eval-metric", "x y"],
    ("plot curves", "window"): ["plot", "curves", "--run", ".", "--window", "0"],
    ("plot curves", "reference"): ["plot", "curves", "--reference", "PID=high"],
    ("plot curves", "out"): ["plot", "curves", "--run", ".", "--out", "c.jpg"],
    ("plot episode", "checkpoint"): ["plot", "episode", "--checkpoint", "/nonexistent"],
    ("plot episode", "which"): ["plot", "episode", "--which", "middle"],
    ("plot episode", "label"): ["plot", "episode", "--label", ""],
    ("plot episode", "policy"): ["plot", "episode", "--policy", "no-such-policy"],
    ("plot episode", "fixed_pid"): ["plot", "episode", "--fixed-pid=0"],
    ("plot episode", "simulator_pid"): ["plot", "episode", "--simulator-pid=0"],
    ("plot episode", "smooth_pid"): ["plot", "episode", "--smooth-pid=0"],
    ("plot episode", "train_current_pid"): ["plot", "episode", "--train-current-pid=0"],
    ("plot episode", "scenario"): ["plot", "episode", "--scenario", "s7"],
    ("plot episode", "seed"): ["plot", "episode", "--fixed-pid", "--seed", "x"],
    ("plot episode", "episodes"): ["plot", "episode", "--episodes", "0"],
    ("plot episode", "index"): ["plot", "episode", "--index", "-2"],
    ("plot episode", "out"): ["plot", "episode", "--out", "episode.jpg"],
    ("demo", "log_dir"): ["demo", "--log-dir", "pyproject.toml"],
    ("demo", "scenarios"): ["demo", "--scenarios", ","],
    ("demo", "episodes"): ["demo", "--episodes", "1.5"],
    ("demo", "overrides"): ["demo", "total_frames"],
}


def _arguments():
    """``(command, action)`` for every argument of the parser and of its sub-commands,
    at every depth (``command`` "plot curves" for ``plot curves``' own options)."""
    out = []

    def walk(command, parser):
        for action in parser._actions:
            if isinstance(action, argparse._HelpAction):
                continue
            out.append((command, action))
            if isinstance(action, argparse._SubParsersAction):
                for name, sub in action.choices.items():
                    walk(name if command is None else f"{command} {name}", sub)

    walk(None, cli.build_parser())
    return out


def _name(action) -> str:
    """How argparse names the argument in its messages."""
    if action.option_strings:
        return "/".join(action.option_strings)
    return action.metavar or action.dest


@pytest.mark.parametrize(
    "command, action",
    _arguments(),
    ids=lambda v: v.dest if isinstance(v, argparse.Action) else str(v),
)
def test_every_argument_of_every_subcommand_is_checked_where_it_is_parsed(
    command, action, capsys
):
    key = (command, action.dest)
    assert key in BAD, f"{key}: a new argument; add a bad value for it to BAD"
    takes_value = action.nargs != 0 and not isinstance(
        action, argparse._SubParsersAction
    )
    if takes_value:  # a value is checked by its type or its choices, not left to later
        assert action.choices is not None or action.type not in (None, str, int, float)
    assert cli.main(BAD[key]) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err  # one line, no usage block, no traceback
    assert f"argument {_name(action)}" in lines[0] or _name(action) in lines[0]
    assert "error" in lines[0] and "Traceback" not in captured.err


def test_the_bad_values_table_names_no_argument_that_is_gone():
    assert set(BAD) == {(c, a.dest) for c, a in _arguments()}


def test_help_still_exits_0(capsys):
    assert cli.main(["evaluate", "--help"]) == 0
    assert "--episodes" in capsys.readouterr().out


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


def test_evaluate_prints_the_compact_table_and_writes_the_full_one(tmp_path, capsys):
    argv = ["evaluate", "--fixed-pid", "--scenarios", "s1,s3", "--episodes", "2"]
    assert cli.main([*argv, "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out.splitlines()
    blank = out.index("")  # then the control-quality block
    table = [line for line in out[:blank] if line.startswith(("scenario", "s1", "s3"))]
    assert table[0].split()[:2] == ["scenario", "controller"]
    assert [line.split()[:2] for line in table[1:]] == [["s1", "PID"], ["s3", "PID"]]
    tables = [line for line in out if not line.startswith("full table")]
    assert max(len(line) for line in tables) <= TERMINAL_WIDTH
    assert out[blank + 1].startswith("control quality")
    full = (tmp_path / "table1.md").read_text()
    assert "PID RMSE (a)" in full and (tmp_path / "table1.csv").is_file()


def _help_texts(parser):
    """The ``--help`` output of ``parser`` and of every sub-command under it."""
    texts = [parser.format_help()]
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            texts += [t for sub in action.choices.values() for t in _help_texts(sub)]
    return texts


def test_help_texts_are_plain_text_without_rest_markup():
    texts = _help_texts(cli.build_parser())
    assert len(texts) == 7  # torchrl-bier, train, evaluate, plot, curves, episode, demo
    for text in texts:
        assert "``" not in text and ":class:" not in text and ":func:" not in text


def test_plot_curves_parses_each_run_once_and_pools_a_label(tmp_path, monkeypatch):
    seen = {}

    def plot_runs(runs, out, **kwargs):
        seen.update(runs)
        return out

    monkeypatch.setattr("torchrl_bier.training.plots.plot_runs", plot_runs)
    a, b, c = (tmp_path / n for n in ("a", "b", "c"))
    for folder in (a, b, c):
        folder.mkdir()
    argv = [
        "plot",
        "curves",
        "--run",
        f"X={a},{b}",
        "--run",
        f"X={c}",
        "--run",
        f"{c}/",
    ]
    assert cli.main([*argv, "--out", str(tmp_path / "p.png")]) == 0
    assert seen == {"X": [str(a), str(b), str(c)], "c": [f"{c}/"]}
