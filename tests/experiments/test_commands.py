"""The study's commands name the interpreter ``python`` (what ``run_meta.json`` and the logs
record, free of this machine's paths) and run as the interpreter that runs the study."""

import sys

from experiments.runner.commands import PYTHON, default_base, executable
from experiments.runner.processes import ProcessGroup


def test_the_default_command_is_recorded_as_python():
    assert default_base() == ["python", "-m", "torchrl_bier.cli"]
    assert PYTHON == "python"


def test_python_runs_as_this_interpreter_and_is_logged_as_python(tmp_path):
    log = tmp_path / "x.log"
    cmd = ["python", "-c", "import sys; print('child:', sys.executable)"]
    assert ProcessGroup().run(cmd, log_path=str(log), cwd=str(tmp_path)) == 0
    text = log.read_text()
    assert "$ python -c import sys" in text  # the command as recorded
    assert f"child: {sys.executable}" in text  # the interpreter it ran as
    # an argument that merely contains the word stays as it is
    assert executable(["nice", "python", "x=python"]) == [
        "nice",
        sys.executable,
        "x=python",
    ]
