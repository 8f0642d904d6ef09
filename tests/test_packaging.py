"""What `pip install torchrl-bier` gets: every module and data file of the package, nothing else;
and what it asks for: dependency ranges, the lock of make test, the compatibility run."""

import glob
import os
import shutil
import subprocess
import sys
import zipfile

import pytest
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name
from packaging.version import Version

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10: the test extra installs tomli
    import tomli as tomllib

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
    for name in ("pyproject.toml", "README.md", "LICENSE", *tracked_package_files()):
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
            "-v",  # the build backend's output, warnings included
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
        return set(z.namelist()), entry_points, proc.stdout + proc.stderr


def test_the_wheel_holds_every_tracked_file_of_the_package(wheel_names):
    names, _, _ = wheel_names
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
    names, entry_points, _ = wheel_names
    top = {n.split("/")[0] for n in names}
    assert top - {"torchrl_bier"} == {n for n in top if n.endswith(".dist-info")}, (
        top
    )  # no tests/, experiments/
    assert "torchrl-bier = torchrl_bier.cli:main" in entry_points
    # no gymnasium.envs entry point: Gymnasium 1.x loads none (the package registers its
    # id on import; torchrl_bier/envs/gym_registration.py)
    assert "[gymnasium.envs]" not in entry_points


def test_the_license_is_an_spdx_expression_and_the_build_warns_of_nothing(
    wheel_names,
):
    names, _, log = wheel_names
    project = _pyproject()["project"]
    assert project["license"] == "MIT" and project["license-files"] == ["LICENSE"]
    assert not any("License ::" in c for c in project.get("classifiers", []))
    assert "Permission is hereby granted" in open(os.path.join(REPO, "LICENSE")).read()
    assert any(n.endswith(".dist-info/licenses/LICENSE") for n in names)
    # setuptools' deprecation of the TOML-table license (and any other) is gone
    assert "deprecated" not in log.lower(), log
    requires = _pyproject()["build-system"]["requires"]
    assert any(
        Requirement(r).name == "setuptools"
        and Requirement(r).specifier.contains("77")
        and not Requirement(r).specifier.contains("76.9")
        for r in requires
    )


# ----------------------------------------------------------------- dependency contract
#: The dependencies whose oldest and newest allowed versions the compatibility run installs
#: (make test-compat): each a range from the oldest version tested to the newest published.
RANGED = ("torch", "torchrl", "tensordict", "gymnasium", "mujoco", "numpy", "omegaconf")


def _pyproject() -> dict:
    with open(os.path.join(REPO, "pyproject.toml"), "rb") as f:
        return tomllib.load(f)


def _pins(name: str) -> dict[str, Version]:
    """``{package: version}`` of a requirements file of exact pins."""
    pins = {}
    with open(os.path.join(REPO, "requirements", name)) as f:
        for line in f:
            line = line.split("#")[0].strip()
            if line:
                req = Requirement(line)
                (spec,) = req.specifier
                assert spec.operator == "==", f"{name}: {line!r} is not an exact pin"
                pins[canonicalize_name(req.name)] = Version(spec.version)
    return pins


def _requirements(*extras: str) -> list[Requirement]:
    """The project's requirements that apply here: its dependencies and those of ``extras``,
    following ``torchrl-bier[...]`` self-references (``dev``)."""
    project = _pyproject()["project"]
    optional = project["optional-dependencies"]
    lines, todo, seen = list(project["dependencies"]), list(extras), set()
    reqs = []
    while lines or todo:
        if not lines:
            extra = todo.pop()
            if extra not in seen:
                seen.add(extra)
                lines += optional[extra]
            continue
        req = Requirement(lines.pop())
        if canonicalize_name(req.name) == "torchrl-bier":
            todo += sorted(req.extras)
        elif req.marker is None or req.marker.evaluate():
            reqs.append(req)
    return reqs


def test_the_core_dependencies_are_ranges_from_the_oldest_tested_to_the_newest_tested():
    deps = {
        canonicalize_name(r.name): r
        for r in map(Requirement, _pyproject()["project"]["dependencies"])
    }
    oldest, newest = _pins("compat-oldest.txt"), _pins("compat-newest.txt")
    for name in RANGED:
        spec = deps[name].specifier
        assert not any(s.operator == "==" for s in spec), f"{name} is pinned: {spec}"
        (floor,) = [Version(s.version) for s in spec if s.operator == ">="]
        assert [s for s in spec if s.operator == "<"], (
            f"{name} has no upper bound: {spec}"
        )
        # the floor is what the compatibility run installs at its oldest end
        assert oldest[name] == floor, (name, str(oldest[name]), str(floor))
        assert newest[name] in spec, (name, str(newest[name]), str(spec))
        assert newest[name] >= oldest[name], name
    for name, req in deps.items():  # both ends satisfy every dependency
        for end, pins in (("oldest", oldest), ("newest", newest)):
            assert pins[name] in req.specifier, (end, name, str(pins[name]))


def test_the_lock_pins_every_requirement_of_the_dev_install_inside_its_range():
    lock = _pins("lock.txt")
    for req in _requirements("dev"):
        name = canonicalize_name(req.name)
        assert name in lock, f"{name} is not in requirements/lock.txt"
        assert lock[name] in req.specifier, (name, str(lock[name]), str(req.specifier))


def test_make_installs_the_lock_and_ci_runs_the_compatibility_run():
    with open(os.path.join(REPO, "Makefile")) as f:
        makefile = f.read()
    assert '-c requirements/lock.txt -e ".[dev]"' in makefile
    assert "$(STAMP): pyproject.toml requirements/lock.txt" in makefile
    with open(os.path.join(REPO, ".ci", "run")) as f:
        assert "make test-compat" in [line.strip() for line in f]
