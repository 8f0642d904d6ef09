"""Under CI=true the suite's Hypothesis examples are derandomised: the same in every process."""

import os
import subprocess
import sys
from pathlib import Path

CONFTEST = Path(__file__).with_name("conftest.py")

SCRIPT = f"""
import runpy
runpy.run_path({str(CONFTEST)!r})
from hypothesis import given, settings, strategies as st
seen = []
@given(st.lists(st.floats(allow_nan=False), min_size=1), st.text())
def probe(xs, s):
    seen.append((xs, s))
probe()
d = settings.default
print(d.derandomize, d.print_blob, d.database, repr(seen[:20]))
"""


# the variables by which Hypothesis recognises a CI service by itself (then it loads "ci" too)
CI_VARIABLES = (
    "CI",
    "TF_BUILD",
    "BUILDKITE",
    "CIRCLECI",
    "CIRRUS_CI",
    "CODEBUILD_BUILD_ID",
    "GITHUB_ACTIONS",
    "GITLAB_CI",
    "HEROKU_TEST_RUN_ID",
    "TEAMCITY_VERSION",
    "bamboo.buildKey",
    "__TOX_ENVIRONMENT_VARIABLE_ORIGINAL_CI",
)


def _run(ci: str | None, hash_seed: str) -> str:
    env = {k: v for k, v in os.environ.items() if k not in CI_VARIABLES}
    env.update(
        PYTHONHASHSEED=hash_seed,
        OMP_NUM_THREADS="1",
        **({"CI": ci} if ci is not None else {}),
    )
    out = subprocess.run(
        [sys.executable, "-c", SCRIPT],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    )
    return out.stdout


def test_ci_profile_is_derandomised_and_prints_the_blob():
    first, second = _run("true", "1"), _run("true", "2")
    assert first.startswith("True True None ")
    assert (
        first == second
    )  # the same examples in two processes with different string hashing
    assert _run(None, "1").startswith(
        "False False "
    )  # elsewhere: the default (random) profile
