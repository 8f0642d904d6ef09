"""What `pip install torchrl-bier` gets: every module and data file of the package, nothing else."""

import glob
import os
import shutil
import subprocess
import sys
import zipfile

import pytest

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def tracked_package_files() -> list[str]:
    """The package's files as git tracks them (what a clean clone holds: an ignored or untracked
    file here would be missing there)."""
    out = subprocess.run(
        ["git", "ls-files", "torchrl_bier"],
        cwd=REPO,
        capture_output=True,
        text=True,
        check=True,
    )
    return [line for line in out.stdout.splitlines() if line.strip()]


@pytest.fixture(scope="module")
def wheel_names(tmp_path_factory):
    out = tmp_path_factory.mktemp("wheel")
    src = tmp_path_factory.mktemp(
        "source"
    )  # a copy of the tracked files: building here would leave build/
    for name in ("pyproject.toml", "README.md", *tracked_package_files()):
        (src / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(os.path.join(REPO, name), src / name)
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "--no-deps",
            "--no-build-isolation",
            "-q",
            "-w",
            str(out),
            str(src),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    if proc.returncode != 0:
        pytest.fail(
            "building the wheel failed (setuptools comes with the `test` "
            f"extra):\n{proc.stdout}\n{proc.stderr}"
        )
    (wheel,) = glob.glob(str(out / "*.whl"))
    with zipfile.ZipFile(wheel) as z:
        entry_points = next(
            z.read(n).decode()
            for n in z.namelist()
            if n.endswith(".dist-info/entry_points.txt")
        )
        return set(z.namelist()), entry_points


def test_the_wheel_holds_every_tracked_file_of_the_package(wheel_names):
    names, _ = wheel_names
    expected = set(tracked_package_files())
    assert {
        "torchrl_bier/__init__.py",
        "torchrl_bier/data/fixed_pid_poles.json",
        "torchrl_bier/data/policies/uuv-bier.pt",
        "torchrl_bier/data/policies/uuv-bier.json",
    } <= expected
    missing = sorted(expected - names)
    assert not missing, (
        f"tracked but not packaged (add them to [tool.setuptools.package-data]): {missing}"
    )


def test_the_wheel_holds_nothing_but_the_package_and_declares_its_entry_points(
    wheel_names,
):
    names, entry_points = wheel_names
    top = {n.split("/")[0] for n in names}
    assert top - {"torchrl_bier"} == {n for n in top if n.endswith(".dist-info")}, (
        top
    )  # no tests/, experiments/
    assert "torchrl-bier = torchrl_bier.cli:main" in entry_points
    assert (
        "[gymnasium.envs]" in entry_points
        and "torchrl_bier.envs.gym_registration:register_envs" in entry_points
    )
