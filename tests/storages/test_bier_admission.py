"""The pure admission functions against direct loops."""

import math
import random

import torch

from torchrl_bier.storages.admission import (
    empty_trajectory_table,
    outgoing_rewards,
    running_mean_admission,
    stream_trajectory_keys,
    stride_keep_with_links,
)


def test_stream_keys_match_loop():
    rng = random.Random(0)
    E, T = 3, 40
    env_keys = [-1, -2, -3]
    next_key = -4
    for _ in range(5):
        starts = [[rng.random() < 0.15 for _ in range(T)] for _ in range(E)]
        keys, last, new_next = stream_trajectory_keys(
            torch.tensor(starts), torch.tensor(env_keys), next_key
        )
        # loop reference: starts are numbered in time-major order
        expect = [[0] * T for _ in range(E)]
        current = list(env_keys)
        for t in range(T):
            for e in range(E):
                if starts[e][t]:
                    current[e] = next_key
                    next_key -= 1
                expect[e][t] = current[e]
        assert keys.tolist() == expect
        assert last.tolist() == current and new_next == next_key
        env_keys = current


def test_stride_with_links_matches_loop_across_batches():
    rng = random.Random(1)
    for stride, cap in ((1, 50), (2, 37), (3, 1000)):
        table, next_number, cursor = empty_trajectory_table(), 0, 0
        count, number, last_slot = {}, {}, {}
        _ring = [
            None
        ] * cap  # slot -> (number, position in its trajectory's stored rows)
        open_ids, next_id = [0, 1, 2], 3
        for _ in range(40):
            n = rng.randint(1, 30)
            tids, ends, store = [], [], []
            for _ in range(n):
                tid = rng.choice(open_ids)
                end = rng.random() < 0.1
                tids.append(tid)
                ends.append(end)
                store.append(rng.random() < 0.9)
                if end:
                    open_ids.remove(tid)
                    open_ids.append(next_id)
                    next_id += 1
            keep, numbers, links, table, next_number = stride_keep_with_links(
                torch.tensor(tids),
                torch.tensor(ends),
                table,
                stride=stride,
                next_number=next_number,
                cursor=cursor,
                capacity=cap,
                store=torch.tensor(store),
            )
            # loop reference
            exp_keep, exp_numbers, exp_links, j = [], [], [], 0
            kept_total = sum(
                1
                for i, tid in enumerate(tids)
                if count.get(tid, 0) % stride == 0 and store[i]
            )
            for i, tid in enumerate(tids):
                if tid not in number:
                    number[tid] = len(number)
                c = count.get(tid, 0)
                kept = c % stride == 0 and store[i]
                exp_keep.append(kept)
                count[tid] = c + 1
                if kept:
                    slot = (cursor + j) % cap if j >= kept_total - cap else -1
                    exp_numbers.append(number[tid])
                    exp_links.append(last_slot.get(tid, -1))
                    last_slot[tid] = slot
                    j += 1
            assert keep.tolist() == exp_keep
            assert numbers.tolist() == exp_numbers
            assert links.tolist() == exp_links
            cursor = (cursor + kept_total) % cap
            for i, tid in enumerate(tids):
                if ends[i]:
                    last_slot.pop(tid, None)
            # the table holds exactly the open trajectories
            assert sorted(table["key"].tolist()) == sorted(
                t for t in open_ids if t in count
            )
            for key, num, cnt, ls in zip(
                *(table[k].tolist() for k in ("key", "number", "count", "last_slot")),
                strict=False,
            ):
                assert (
                    num == number[key]
                    and cnt == count[key] % stride
                    and ls == last_slot.get(key, -1)
                )


def test_running_mean_matches_fsum_and_is_cut_invariant():
    rng = random.Random(2)
    window = 17
    stream = [
        rng.choice([0.0, 1.0, 2.0, 0.5]) if rng.random() < 0.5 else rng.gauss(0, 1)
        for _ in range(400)
    ]
    expected = []
    for i, r in enumerate(stream):
        prev = stream[max(0, i - window) : i]
        expected.append(
            True
            if not prev
            else r
            >= math.fsum(prev) / len(prev) - 1e-9 * abs(math.fsum(prev) / len(prev))
        )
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
        assert math.isclose(
            total, math.fsum(stream[seen - window : seen]), abs_tol=1e-9
        )


def test_constant_reward_is_always_admitted():
    window = 50
    r = torch.full((1000,), 0.1, dtype=torch.float64)
    out = outgoing_rewards(r, torch.zeros(window, dtype=torch.float64), 0, window)
    admit, _ = running_mean_admission(r, out, 0.0, 0, window)
    assert bool(admit.all())
