"""The tanh-squashed Gaussian of SAC as pure functions, numerically equal to TorchRL's
``TanhNormal`` (``safe_tanh=True``, ``tanh_loc=False``, ``event_dims=1``).

``a = c + h * safe_tanh(x)``, ``x ~ N(loc, scale)``, ``c = (high + low) / 2``,
``h = (high - low) / 2``; for the same RNG state the sample, its log-density and their
gradients equal ``TanhNormal``'s (:guide:`docs/design-notes.md#agents-tanh-normal`).
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import Tensor
from torchrl.modules.distributions.utils import safetanh_noeps

_LOG_SQRT_2PI = math.log(math.sqrt(2 * math.pi))
_LOG2 = math.log(2.0)


def squash_constants(low: Tensor, high: Tensor) -> tuple[Tensor, Tensor, Tensor]:
    """``(center, half_range, log|half_range|)`` of the box ``[low, high]``.

    Examples:
        >>> squash_constants(torch.tensor([0.0]), torch.tensor([2.0]))
        (tensor([1.]), tensor([1.]), tensor([0.]))
    """
    center = (high + low) / 2
    half_range = (high - low) / 2
    return center, half_range, half_range.abs().log()


def tanh_normal_log_prob_from_preimage(
    x: Tensor,
    loc: Tensor,
    scale: Tensor,
    low: Tensor | None = None,
    high: Tensor | None = None,
    *,
    constants=None,
) -> Tensor:
    """Log-density of ``a = squash(x)`` given the pre-tanh value ``x`` (summed over the last dim).

    Pass either ``low`` and ``high`` or ``constants=squash_constants(low, high)``.

    Examples:
        >>> loc, scale = torch.zeros(2, 3), torch.ones(2, 3)
        >>> lp = tanh_normal_log_prob_from_preimage(torch.zeros(2, 3), loc, scale,
        ...     -torch.ones(3), torch.ones(3))
        >>> torch.allclose(lp, torch.full((2,), 3 * -math.log(math.sqrt(2 * math.pi))))
        True
    """
    _, _, log_half_range = (
        squash_constants(low, high) if constants is None else constants
    )
    var = scale**2
    log_normal = -((x - loc) ** 2) / (2 * var) - scale.log() - _LOG_SQRT_2PI
    ladj = 2.0 * (_LOG2 - x - F.softplus(-2.0 * x)) + log_half_range
    return log_normal.sum(-1) - ladj.sum(-1)


def squash(
    x: Tensor, low: Tensor | None = None, high: Tensor | None = None, *, constants=None
) -> Tensor:
    """``(high + low)/2 + (high - low)/2 * safe_tanh(x)``: a pre-tanh value to the action box.

    Examples:
        >>> [round(v, 4) for v in squash(torch.tensor([0.0, 100.0]), torch.tensor(0.0),
        ...     torch.tensor(2.0)).tolist()]
        [1.0, 2.0]
    """
    center, half_range, _ = (
        squash_constants(low, high) if constants is None else constants
    )
    return center + half_range * safetanh_noeps(x)


def tanh_normal_rsample_and_log_prob(
    loc: Tensor,
    scale: Tensor,
    low: Tensor | None = None,
    high: Tensor | None = None,
    *,
    constants=None,
    generator: torch.Generator | None = None,
) -> tuple[Tensor, Tensor]:
    """Reparameterised sample in ``[low, high]`` and its log-density (as TanhNormal's).

    Pass either ``low`` and ``high`` or ``constants=squash_constants(low, high)``.

    Examples:
        >>> from torchrl.modules import TanhNormal
        >>> loc, scale, low, high = torch.randn(4, 2), torch.rand(4,
        ...     2) + 0.1, torch.zeros(2), torch.full((2,), 3.0)
        >>> _ = torch.manual_seed(0); a, lp = tanh_normal_rsample_and_log_prob(loc,
        ...     scale, low, high)
        >>> _ = torch.manual_seed(0); a2, lp2 = TanhNormal(loc, scale, low=low,
        ...     high=high).rsample_and_log_prob()
        >>> torch.allclose(a, a2) and torch.allclose(lp, lp2)
        True
    """
    constants = squash_constants(low, high) if constants is None else constants
    eps = torch.empty(loc.shape, dtype=loc.dtype, device=loc.device).normal_(
        generator=generator
    )
    x = loc + eps * scale
    return squash(x, constants=constants), tanh_normal_log_prob_from_preimage(
        x, loc, scale, constants=constants
    )
