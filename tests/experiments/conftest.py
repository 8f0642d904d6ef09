"""Fixtures of the study runner's tests."""

import pytest


def pytest_configure(config):
    # pytest-xdist registers it; without xdist (-p no:xdist) the Ray tests still carry it
    config.addinivalue_line(
        "markers",
        "xdist_group(name): tests that share one xdist worker (--dist loadgroup)",
    )


@pytest.fixture
def calls(tmp_path, monkeypatch):
    path = str(tmp_path / "calls.jsonl")
    monkeypatch.setenv("FAKE_TRAINER_CALLS", path)
    monkeypatch.delenv("FAKE_TRAINER_KILL", raising=False)
    return path
