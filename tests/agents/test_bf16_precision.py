"""``precision="bf16"``: bf16 matmuls with fp32 master weights, and how close it stays to fp32.

Tolerances and why:

* the loss values of one update on the same batch: relative 1e-2. The last layer of every
  network and every reduction run in fp32, so a loss only carries the bf16 rounding of the hidden
  activations and weights (unit roundoff 2^-9 ~ 2e-3 per rounding, a few roundings per layer,
  largely averaged out over the 256 rows); measured about 3e-4.
* the gradient of every parameter tensor: norm-wise relative error <= 0.1 and cosine similarity
  >= 0.99. Backward propagates bf16-rounded activation gradients through every bf16 layer, and
  weight gradients are bf16 products of bf16 inputs, so element-wise errors are of the order of
  a few 2^-9 relative to the largest terms of each sum (and larger relative to small elements);
  measured 3-6 % norm-wise with cosine >= 0.998 at the UUV and Hopper sizes.
* loss curves over a fixed stream of 100 batches (same initial parameters, same batches, same
  noise draws): each 50-update window mean within 0.5 % of fp32's (relative to the mean absolute
  fp32 loss), and the median per-update gap below 0.5 %. Adam normalises each gradient, so the
  small gradient errors move the parameters by a small fraction of a step (lr 3e-4); measured
  below 0.05 % over 100 batches and below 0.1 % (window means of the Q, V and actor losses) over
  1,000, with ``benchmarks/bf16_loss_curves.py`` (docs/benchmarks/sac_update.md).
"""

import importlib
import os

import pytest
import torch
from torch.utils._python_dispatch import TorchDispatchMode
from torchrl.data import Bounded

from tests.agents.helpers import make_batch, uuv_spec
from torchrl_bier.agents.fast_sac_loss import FastSACLoss
from torchrl_bier.agents.sac import SACAgentConfig, make_sac_agent

pytestmark = pytest.mark.filterwarnings("ignore:No target network updater")
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

CASES = {
    # the paper's UUV agent (v1, full-batch critics) and the MuJoCo v2 agent at Hopper's sizes
    "v1-uuv": (
        SACAgentConfig(full_batch_critics=True, shuffle_batch=False),
        126,
        uuv_spec(),
    ),
    "v1-uuv-split": (SACAgentConfig(num_cells=(128, 128)), 126, uuv_spec()),
    "v2-hopper": (
        SACAgentConfig.original_sac_v2(),
        11,
        Bounded(low=-1.0, high=1.0, shape=(3,)),
    ),
}


def _agents(case, seed=0):
    config, obs, spec = CASES[case]
    out = {}
    for precision in ("fp32", "bf16"):
        torch.manual_seed(seed)
        out[precision] = make_sac_agent(
            observation_spec_or_dim=obs,
            action_spec=spec,
            config=config.replace(precision=precision),
            seed=seed,
        )
    return out, obs, spec


class _MatmulLog(TorchDispatchMode):
    """Records ``(dtype, dims)`` of every matrix product (forward and backward)."""

    def __init__(self):
        super().__init__()
        self.calls = []

    def __torch_dispatch__(self, func, types, args=(), kwargs=None):
        aten = torch.ops.aten
        packet = func.overloadpacket
        if packet in (aten.mm, aten.bmm):
            a, b = args[0], args[1]
        elif packet in (aten.addmm, aten.baddbmm):
            a, b = args[1], args[2]
        else:
            return func(*args, **(kwargs or {}))
        self.calls.append((a.dtype, (a.shape[-2], a.shape[-1], b.shape[-1])))
        return func(*args, **(kwargs or {}))


@pytest.mark.parametrize("case", ["v1-uuv", "v2-hopper"])
def test_bf16_runs_every_wide_matmul_in_bf16_and_the_narrow_ones_in_fp32(case):
    agents, obs, spec = _agents(case)
    batch = make_batch(256, obs, spec, seed=1)
    logs = {}
    for precision, agent in agents.items():
        log = _MatmulLog()
        with log:
            agent.update(batch.clone())
        logs[precision] = log.calls
    assert logs["fp32"] and all(dtype == torch.float32 for dtype, _ in logs["fp32"])
    # bf16: a product runs in bf16 exactly when all its dimensions are >= 64 (hidden layers, the
    # 126-wide observation inputs of the UUV), forward and backward; the output layers (1 or 2 x act
    # units), the action columns and Hopper's 11/14-wide inputs stay fp32
    for dtype, dims in logs["bf16"]:
        expected = torch.bfloat16 if min(dims) >= 64 else torch.float32
        assert dtype == expected, (dtype, dims)
    flops = {torch.bfloat16: 0, torch.float32: 0}
    for dtype, (m, k, n) in logs["bf16"]:
        flops[dtype] += 2 * m * k * n
    assert flops[torch.bfloat16] > 0.75 * sum(flops.values())
    assert len(logs["bf16"]) == len(
        logs["fp32"]
    )  # the same products, in another precision


@pytest.mark.parametrize("case", ["v1-uuv", "v2-hopper"])
def test_bf16_keeps_fp32_master_weights_gradients_optimizer_state_and_losses(case):
    agents, obs, spec = _agents(case)
    agent = agents["bf16"]
    batch = make_batch(256, obs, spec, seed=2)
    out = agent.loss_module(batch.clone())
    assert all(out[k].dtype == torch.float32 for k in out.keys())
    agent.update(batch.clone())
    for name, p in agent.loss_module.named_parameters():
        assert p.dtype == torch.float32, name
        assert p.grad is None or p.grad.dtype == torch.float32, name
    for opt in agent.optimizers.values():
        for state in opt.state.values():
            assert all(
                v.dtype == torch.float32 for k, v in state.items() if k != "step"
            ), state.keys()
    assert (
        batch.get("td_error", None) is None or batch["td_error"].dtype == torch.float32
    )


@pytest.mark.parametrize("case", ["v1-uuv", "v1-uuv-split", "v2-hopper"])
def test_bf16_losses_and_gradients_close_to_fp32_on_the_same_batch(case):
    agents, obs, spec = _agents(case, seed=3)
    batch = make_batch(256, obs, spec, seed=4)
    results = {}
    for precision, agent in agents.items():
        work = batch.clone()
        torch.manual_seed(7)
        out = agent.loss_module(work)
        total = sum(out[k] for k in out.keys() if k.startswith("loss_"))
        for p in agent.loss_module.parameters():
            p.grad = None
        total.backward()
        grads = {
            n: p.grad
            for n, p in agent.loss_module.named_parameters()
            if p.grad is not None
        }
        results[precision] = (out, grads, work["td_error"])
    (o32, g32, td32), (o16, g16, td16) = results["fp32"], results["bf16"]
    for key in o32.keys():
        torch.testing.assert_close(o16[key], o32[key], rtol=1e-2, atol=1e-6, msg=key)
    assert g16.keys() == g32.keys() and len(g32) > 10
    for name, g in g32.items():
        rel = float((g16[name] - g).norm() / g.norm())
        cos = float(
            torch.nn.functional.cosine_similarity(g16[name].flatten(), g.flatten(), 0)
        )
        assert rel <= 0.1 and cos >= 0.99, (name, rel, cos)
    # td_error: the same per-row quantity, within bf16's reach relative to its scale
    assert float((td16 - td32).detach().abs().max()) <= 1e-2 * float(
        td32.detach().abs().max()
    )


def _curves_module():
    return importlib.import_module("benchmarks.bf16_loss_curves")


@pytest.mark.parametrize("case", ["v1", "v2-hopper"])
def test_bf16_loss_curves_stay_within_half_a_percent_of_fp32_over_100_batches(case):
    curves_mod = _curves_module()
    curves = curves_mod.loss_curves(case, 100)
    keys = ("loss_qvalue", "loss_actor") + (("loss_value",) if case == "v1" else ())
    for row in curves_mod.window_gaps(curves, 50):
        for key in keys:
            assert row[key][2] <= 0.005, (key, row[key])
    per_update = curves_mod.update_gaps(curves)
    for key in keys:
        assert per_update[key][0] <= 0.005, (key, per_update[key])
    # the two runs really differ in arithmetic (not the same computation twice)
    assert curves["fp32"]["loss_qvalue"] != curves["bf16"]["loss_qvalue"]


def test_precision_checks_and_the_fp32_fallback_warning():
    with pytest.raises(ValueError, match="precision"):
        SACAgentConfig(precision="fp16")
    with pytest.raises(ValueError, match="precision"):
        SACAgentConfig(precision="bf16", fast_loss=False)
    cfg = SACAgentConfig(num_cells=(64, 64), precision="bf16")
    agent = make_sac_agent(
        observation_spec_or_dim=70, action_spec=uuv_spec(), config=cfg, seed=0
    )
    loss = agent.loss_module
    assert isinstance(loss, FastSACLoss) and loss.precision == "bf16"
    with pytest.raises(ValueError, match="precision"):
        FastSACLoss(
            loss.actor_network,
            [loss.qvalue_network] * 2,
            loss.value_network,
            precision="half",
        )
    # a batch the fast path cannot take (prioritised weights) runs TorchRL's fp32
    # forward, with one warning
    batch = make_batch(32, 70, uuv_spec(), seed=0)
    batch.set(loss.tensor_keys.priority_weight, torch.rand(32))
    with pytest.warns(UserWarning, match="fp32"):
        out = loss(batch.clone())
    assert torch.isfinite(out["loss_qvalue"])
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        loss(batch.clone())  # warned once only


def test_bf16_needs_the_fast_path_at_construction():
    import torch.nn as nn
    from torchrl.modules import ValueOperator

    from torchrl_bier.agents.sac import make_actor, make_value

    cfg = SACAgentConfig(num_cells=(16,))
    actor = make_actor(observation_dim=4, action_spec=uuv_spec((3,)), config=cfg)

    class Concat(nn.Module):
        def __init__(self):
            super().__init__()
            self.net = nn.Sequential(
                nn.Linear(7, 16), nn.Dropout(0.0), nn.Linear(16, 1)
            )

        def forward(self, obs, act):
            return self.net(torch.cat([obs, act], -1))

    qs = [ValueOperator(Concat(), in_keys=["observation", "action"]) for _ in range(2)]
    with pytest.raises(ValueError, match="fast path"):
        FastSACLoss(
            actor,
            qs,
            make_value(observation_dim=4, config=cfg),
            loss_function="l2",
            fixed_alpha=True,
            delay_qvalue=False,
            precision="bf16",
        )


def test_bf16_checkpoint_loads_into_an_fp32_agent():
    agents, obs, spec = _agents("v2-hopper", seed=5)
    agents["bf16"].update(make_batch(64, obs, spec, seed=5))
    agents["fp32"].load_state_dict(agents["bf16"].state_dict())
    a, b = (
        agents["bf16"].loss_module.state_dict(),
        agents["fp32"].loss_module.state_dict(),
    )
    assert all(torch.equal(a[k], b[k]) for k in a)
