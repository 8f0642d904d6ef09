"""Test-suite wide settings: one thread per process (the machine has two cores), and Hypothesis
profiles.

Under ``CI=true`` Hypothesis runs the ``"ci"`` profile: derandomised (the examples are a function of
the test, so a failure in CI fails the same way on a laptop), no example database (nothing carried
between runs), no deadline (a loaded runner does not fail a test for being slow), and the
reproduction blob of a failure printed (``@reproduce_failure``), so a failure can be replayed.
Elsewhere the default profile applies (random examples, database under ``.hypothesis/``).
"""
import os

import torch
from hypothesis import settings

torch.set_num_threads(1)

settings.register_profile("ci", derandomize=True, database=None, deadline=None, print_blob=True)
if os.environ.get("CI") == "true":
    settings.load_profile("ci")
