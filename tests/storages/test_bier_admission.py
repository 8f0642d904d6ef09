"""The pure admission functions against direct loops."""
import math
import random

import torch

from torchrl_bier.storages.admission import (
    outgoing_rewards,
    running_mean_admission,
    stride_keep_by_stream,
    stride_keep_by_trajectory,
)


def test_stride_by_stream_matches_loop():
    rng = random.Random(0)
    for stride in (1, 2, 3):
        E, T = 3, 40
        starts = [[rng.random() < 0.15 for _ in range(T)] for _ in range(E)]
        carry = [rng.randrange(stride) for _ in range(E)]
        keep, new_carry = stride_keep_by_stream(
            torch.tensor(starts), torch.tensor(carry), stride
        )
        for e in range(E):
            c = carry[e]
            for t in range(T):
                if starts[e][t]:
                    c = 0
                assert bool(keep[e, t]) == (c % stride == 0)
                c += 1
            assert int(new_carry[e]) == c % stride


def test_stride_by_trajectory_matches_loop_across_batches():
    rng = random.Random(1)
    stride = 3
    ids_table = torch.zeros(0, dtype=torch.long)
    counts_table = torch.zeros(0, dtype=torch.long)
    counts = {}
    ended = set()
    open_ids = [0, 1, 2]
    next_id = 3
    for _ in range(30):
        n = rng.randint(1, 25)
        tids, ends = [], []
        for _ in range(n):
            tid = rng.choice(open_ids)
            end = rng.random() < 0.1
            tids.append(tid)
            ends.append(end)
            if end:
                open_ids.remove(tid)
                ended.add(tid)
                open_ids.append(next_id)
                next_id += 1
        keep, ids_table, counts_table = stride_keep_by_trajectory(
            torch.tensor(tids), torch.tensor(ends), ids_table, counts_table, stride
        )
        for i, tid in enumerate(tids):
            c = counts.get(tid, 0)
            assert bool(keep[i]) == (c % stride == 0)
            counts[tid] = c + 1
        # the table holds exactly the open trajectories whose count is not a multiple of stride
        expected = sorted(t for t, c in counts.items() if c % stride and t not in ended)
        assert ids_table.tolist() == expected
        assert counts_table.tolist() == [counts[t] % stride for t in expected]


def test_running_mean_matches_fsum_and_is_cut_invariant():
    rng = random.Random(2)
    window = 17
    stream = [rng.choice([0.0, 1.0, 2.0, 0.5]) if rng.random() < 0.5 else rng.gauss(0, 1) for _ in range(400)]
    expected = []
    for i, r in enumerate(stream):
        prev = stream[max(0, i - window) : i]
        expected.append(True if not prev else r >= math.fsum(prev) / len(prev) - 1e-9 * abs(math.fsum(prev) / len(prev)))
    for cuts in ([400], [1] * 400, [rng.randint(1, 60) for _ in range(40)]):
        history = torch.zeros(window, dtype=torch.float64)
        seen, total, got = 0, 0.0, []
        pos = 0
        for size in cuts:
            chunk = stream[pos : pos + size]
            if not chunk:
                break
            pos += len(chunk)
            r = torch.tensor(chunk, dtype=torch.float64)
            out = outgoing_rewards(r, history, seen, window)
            admit, total = running_mean_admission(r, out, total, seen, window)
            got += admit.tolist()
            for j, v in enumerate(chunk):
                history[(seen + j) % window] = v
            seen += len(chunk)
        assert got == expected[: len(got)]
        assert len(got) == len(stream) or pos < len(stream)
        assert math.isclose(total, math.fsum(stream[seen - window : seen]), abs_tol=1e-9)


def test_constant_reward_is_always_admitted():
    window = 50
    r = torch.full((1000,), 0.1, dtype=torch.float64)
    out = outgoing_rewards(r, torch.zeros(window, dtype=torch.float64), 0, window)
    admit, _ = running_mean_admission(r, out, 0.0, 0, window)
    assert bool(admit.all())
