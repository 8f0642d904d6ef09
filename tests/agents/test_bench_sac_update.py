"""The SAC update benchmark runs end to end and its FLOP count agrees with PyTorch's counter."""

import importlib
import os

import pytest
import torch

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _bench():
    return importlib.import_module("benchmarks.bench_sac_update")


@pytest.mark.filterwarnings("ignore")
def test_benchmark_runs_and_counts_flops_like_pytorch(tmp_path, capsys):
    from torch.utils.flop_counter import FlopCounterMode

    bench = _bench()
    fns, flops, refs, shapes = bench.variants("v1")
    # the floor replays the update's own products: as many FLOPs as the counter saw
    n_flops = sum(2 * torch.Size(a).numel() * b[-1] for _, a, b in shapes)
    assert n_flops == flops["ours-fullQ"]
    assert (
        refs["ours-bf16"] == refs["ours-fullQ"] == "plain-fullQ"
        and refs["ours"] == "plain"
    )
    counter = FlopCounterMode(display=False)
    with counter:
        fns["plain"]()
    assert flops["plain"] == counter.get_total_flops()
    # the fast loss shares the Q networks' observation projections: fewer products than plain,
    # the stock loss runs the actor on s' for nothing: more
    assert flops["ours"] < flops["plain"] < flops["stock"]
    # full-batch critics: both Q networks on every row, still fewer products than
    # plain's full-batch variant
    assert flops["plain"] < flops["ours-fullQ"] < flops["plain-fullQ"]
    assert (
        flops["ours-bf16"] == flops["ours-fullQ"]
    )  # the same products, in another precision
    out = tmp_path / "table.md"
    bench.main(
        [
            "--repeats",
            "1",
            "--iters",
            "1",
            "--warmup",
            "0",
            "--versions",
            "v1",
            "--markdown",
            str(out),
        ]
    )
    text = out.read_text()
    for name in (
        "stock",
        "ours",
        "ours-noshuffle",
        "ours-fullQ",
        "ours-bf16",
        "plain",
        "plain-fullQ",
    ):
        assert f"| v1 | {name} |" in text
    assert "compute floor" in text and "floor at the update" in text
    assert torch.get_num_threads() == 1


@pytest.mark.filterwarnings("ignore")
def test_benchmark_builds_the_hopper_case_with_the_bf16_row():
    bench = _bench()
    fns, flops, refs, shapes = bench.variants("v2-hopper")
    assert set(fns) == {"stock", "ours", "ours-bf16", "plain", "plain-autocast"}
    assert all(refs[name] == "plain" for name in fns)
    assert flops["ours-bf16"] == flops["ours"] > 0
    assert len(shapes) > 0 and all(op == "mm" for op, _, _ in shapes)
