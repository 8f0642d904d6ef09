"""benchmarks/bench_revisions.py: the alternating blocks give the ratio of the two revisions."""

import time

import pytest

from benchmarks import bench_revisions


def _sleeper(seconds):
    return lambda: time.sleep(seconds)


def test_compare_reports_the_ratio_of_head_to_base():
    built = {
        "base": {"fast": _sleeper(0.005), "same": _sleeper(0.005)},
        "head": {"fast": _sleeper(0.015), "same": _sleeper(0.005)},
    }
    rows = bench_revisions.compare(built, blocks=4, calls=2)
    assert [r["workload"] for r in rows] == ["fast", "same"]
    slow, same = rows
    assert slow["ratio"] == pytest.approx(3.0, rel=0.35)
    assert slow["head_us"] > slow["base_us"] >= 5000
    assert same["ratio"] == pytest.approx(1.0, rel=0.35)
    assert slow["q1"] <= slow["ratio"] <= slow["q3"]
    table = bench_revisions.markdown(rows, "abc123", "working tree")
    assert "| workload | base `abc123` (us) | head `working tree` (us) |" in table
    assert table.count("\n") == 3


def test_bad_block_counts_are_refused():
    with pytest.raises(SystemExit):
        bench_revisions.main(["--blocks", "0"])
