"""The README's episode figure shows the shipped policy: its sidecar names the file's hash."""

import hashlib
import json
import os

from experiments import readme_figure
from torchrl_bier.training.policies import policy_dir


def test_the_committed_figure_was_made_from_the_shipped_policy():
    record = json.loads(readme_figure.sidecar_path("s6").read_text())
    with open(os.path.join(policy_dir(), record["policy"] + ".pt"), "rb") as f:
        digest = hashlib.sha256(f.read()).hexdigest()
    assert record["policy_sha256"] == digest, (
        "docs/figures/episode_s6.png shows another policy than the shipped one: run "
        + record["command"]
    )
    assert readme_figure.policy_sha256(record["policy"]) == digest
    assert (readme_figure.ROOT / record["figure"]).is_file()
    readme = (readme_figure.ROOT / "README.md").read_text()
    assert record["figure"] in readme and record["command"] in readme
