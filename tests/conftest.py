"""Test-suite wide settings: one thread per process (the machine has two cores), and Hypothesis
profiles.

Under ``CI=true`` Hypothesis runs the ``"ci"`` profile: derandomised (the examples are a function of
the test, so a failure in CI fails the same way on a laptop: run with ``CI=true``), no example
database (nothing carried between runs), no deadline and no too-slow health check (a loaded runner
does not fail a test for being slow), and the reproduction blob of a failure printed
(``@reproduce_failure``). It is the profile Hypothesis loads by itself on the CI services it
recognises, written out here so that it does not depend on that detection or on the Hypothesis
version. Elsewhere the default profile applies (random examples, database under ``.hypothesis/``).
"""

import os

import torch
from hypothesis import HealthCheck, settings

torch.set_num_threads(1)

settings.register_profile(
    "ci",
    derandomize=True,
    database=None,
    deadline=None,
    print_blob=True,
    suppress_health_check=[HealthCheck.too_slow],
)
if os.environ.get("CI") == "true":
    settings.load_profile("ci")
