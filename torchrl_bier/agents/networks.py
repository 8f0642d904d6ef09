"""Multi-layer perceptrons as the paper configures them, and a batched evaluation of stacked copies.

:class:`PaperMLP` is the paper's network (Chaffre et al. 2023, section III-B);
:func:`stacked_mlp_forward` evaluates ``K`` stacked copies (TorchRL's Q-ensemble
layout); :func:`low_precision_params` and :func:`mlp_forward` run the wide layers in
bfloat16.
See :guide:`docs/design-notes.md#agents-networks`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import torch
from torch import nn

from torchrl_bier.checks import check_int

INITS = ("he_normal", "xavier_uniform", "torch")
"""Weight initialisations: ``he_normal`` (N(0, sqrt(2/fan_in)) on weights and biases),
``xavier_uniform`` (zero biases), ``torch`` (PyTorch's default)."""

_ACTIVATIONS: dict[str, type[nn.Module]] = {
    "leaky_relu": nn.LeakyReLU,
    "relu": nn.ReLU,
    "tanh": nn.Tanh,
    "elu": nn.ELU,
}


def activation_class(activation: str | type[nn.Module]) -> type[nn.Module]:
    """The activation class of a name (``leaky_relu``, ``relu``, ``tanh``, ``elu``) or
    a class.

    Examples:
        >>> activation_class("leaky_relu")
        <class 'torch.nn.modules.activation.LeakyReLU'>
    """
    if isinstance(activation, str):
        if activation not in _ACTIVATIONS:
            raise ValueError(
                f"activation must be one of {sorted(_ACTIVATIONS)} or an nn.Module "
                f"class, got {activation!r}"
            )
        return _ACTIVATIONS[activation]
    if isinstance(activation, type) and issubclass(activation, nn.Module):
        return activation
    raise ValueError(
        f"activation must be a string or an nn.Module class, got {activation!r}"
    )


def init_linear_(layer: nn.Linear, init: str) -> nn.Linear:
    """Initialise one ``nn.Linear`` in place with the named scheme (see :data:`INITS`).

    Examples:
        >>> layer = init_linear_(nn.Linear(100, 10), "he_normal")
        >>> round(float(layer.weight.detach().std()), 1)
        0.1
    """
    if init not in INITS:
        raise ValueError(f"init must be one of {INITS}, got {init!r}")
    if init == "torch":
        return layer
    with torch.no_grad():
        if init == "he_normal":
            std = math.sqrt(2.0 / layer.in_features)
            layer.weight.normal_(0.0, std)
            if layer.bias is not None:
                layer.bias.normal_(0.0, std)
        else:
            nn.init.xavier_uniform_(layer.weight)
            if layer.bias is not None:
                layer.bias.zero_()
    return layer


class PaperMLP(nn.Sequential):
    """An MLP ``[Linear -> (LayerNorm) -> activation] * len(num_cells) -> Linear``.

    The defaults are the paper's network; LayerNorm keeps its ``(1, 0)`` initialisation.

    Args:
        in_features (int): input width.
        out_features (int): output width.

    Keyword Args:
        num_cells (sequence of int): hidden widths (``(256, 256)``).
        layer_norm (bool): LayerNorm before each hidden activation (``True``).
        activation (str or nn.Module class): hidden activation (``"leaky_relu"``,
            slope 0.01).
        init (str): one of :data:`INITS` (``"he_normal"``).

    Raises:
        TypeError, ValueError: a width, ``init`` or ``activation`` that is not allowed.

    Examples:
        >>> net = PaperMLP(126, 18)
        >>> net(torch.zeros(4, 126)).shape
        torch.Size([4, 18])
        >>> [type(m).__name__ for m in net][:3]
        ['Linear', 'LayerNorm', 'LeakyReLU']
    """

    def __init__(
        self,
        in_features: int,
        out_features: int,
        *,
        num_cells: Sequence[int] = (256, 256),
        layer_norm: bool = True,
        activation: str | type[nn.Module] = "leaky_relu",
        init: str = "he_normal",
    ) -> None:
        check_int("in_features", in_features, minimum=1)
        check_int("out_features", out_features, minimum=1)
        num_cells = tuple(num_cells)
        if len(num_cells) == 0:
            raise ValueError("num_cells must hold at least one hidden width, got ()")
        for width in num_cells:
            check_int("num_cells", width, minimum=1)
        if init not in INITS:
            raise ValueError(f"init must be one of {INITS}, got {init!r}")
        act_cls = activation_class(activation)
        layers: list[nn.Module] = []
        fan_in = in_features
        for width in num_cells:
            layers.append(init_linear_(nn.Linear(fan_in, width), init))
            if layer_norm:
                layers.append(nn.LayerNorm(width))
            # in place: the preceding LayerNorm / Linear does not keep its output for
            # backward
            layers.append(
                act_cls(inplace=True)
                if act_cls in (nn.LeakyReLU, nn.ReLU, nn.ELU)
                else act_cls()
            )
            fan_in = width
        layers.append(init_linear_(nn.Linear(fan_in, out_features), init))
        super().__init__(*layers)
        self.in_features = int(in_features)
        self.out_features = int(out_features)
        self.num_cells = num_cells
        self.layer_norm = bool(layer_norm)
        self.activation = act_cls

    def forward(self, *inputs: torch.Tensor) -> torch.Tensor:
        """Evaluate the MLP; several inputs are concatenated along the last dimension first."""
        x = inputs[0] if len(inputs) == 1 else torch.cat(inputs, dim=-1)
        for layer in self:
            x = layer(x)
        return x


def stacked_mlp_plan(
    mlp: nn.Sequential,
) -> list[tuple[str, str, Callable | None]] | None:
    """Describe a ``Linear/LayerNorm/activation`` sequential as ``(kind, name, fn)``
    steps.

    Returns ``None`` when the module holds anything else.

    Examples:
        >>> [kind for kind, _, _ in stacked_mlp_plan(PaperMLP(3, 1, num_cells=(4,)))]
        ['linear', 'layer_norm', 'activation', 'linear']
    """
    if not isinstance(mlp, nn.Sequential):
        return None
    plan: list[tuple[str, str, Callable | None]] = []
    for name, layer in mlp.named_children():
        if isinstance(layer, nn.Linear):
            if layer.bias is None:
                return None
            plan.append(("linear", name, None))
        elif isinstance(layer, nn.LayerNorm):
            if (
                len(layer.normalized_shape) != 1
                or not layer.elementwise_affine
                or layer.bias is None
            ):
                return None
            plan.append(("layer_norm", name, layer.eps))
        elif isinstance(layer, (nn.LeakyReLU, nn.ReLU, nn.Tanh, nn.ELU, nn.Identity)):
            plan.append(("activation", name, layer))
        else:
            return None
    return plan


def stacked_mlp_forward(plan, params, x: torch.Tensor) -> torch.Tensor:
    """Evaluate ``K`` stacked copies of an MLP: ``x`` of shape ``[K, B, in]`` (or ``[B,
    in]``, shared) -> ``[K, B, out]``.

    ``params`` maps ``"<layer>.weight"`` / ``"<layer>.bias"`` (or a nested TensorDict)
    to tensors with a leading dimension ``K``; the gradients land in them.

    Examples:
        >>> nets = [PaperMLP(5, 1, num_cells=(8,)) for _ in range(2)]
        >>> plan = stacked_mlp_plan(nets[0])
        >>> named = [dict(n.named_parameters()) for n in nets]
        >>> params = {k: torch.stack([p[k] for p in named]) for k in named[0]}
        >>> x = torch.randn(2, 3, 5)
        >>> out = stacked_mlp_forward(plan, params, x)
        >>> torch.allclose(out[1], nets[1](x[1]), atol=1e-6)
        True
    """
    per_net = unbind_params(plan, params)
    xs = [x] * len(per_net) if x.dim() == 2 else x.unbind(0)
    return torch.stack(
        [mlp_forward(plan, p, xi) for p, xi in zip(per_net, xs, strict=True)], 0
    )


def unbind_params(plan, params) -> list[dict[str, torch.Tensor]]:
    """Split stacked MLP parameters (leading dim ``K``) into ``K`` flat
    ``{"<layer>.<leaf>": tensor}`` dicts.

    Examples:
        >>> net = PaperMLP(2, 1, num_cells=(3,))
        >>> stacked = {k: torch.stack([v, v]) for k, v in net.named_parameters()}
        >>> len(unbind_params(stacked_mlp_plan(net), stacked))
        2
    """
    flat = _flat_getter(params)
    out: list[dict[str, torch.Tensor]] | None = None
    for kind, name, _ in plan:
        if kind == "activation":
            continue
        for leaf in ("weight", "bias"):
            parts = flat(name, leaf).unbind(0)
            if out is None:
                out = [{} for _ in parts]
            for d, t in zip(out, parts, strict=True):
                d[f"{name}.{leaf}"] = t
    return out


LOW_PRECISION_MIN_FEATURES = 64
"""A Linear layer runs in low precision only when both its widths reach this
(:guide:`docs/design-notes.md#agents-networks`)."""


def low_precision_params(
    plan,
    params,
    dtype: torch.dtype | None,
    *,
    min_features: int = LOW_PRECISION_MIN_FEATURES,
    keep=(),
) -> dict[str, torch.Tensor]:
    """Flat ``{"<layer>.<leaf>": tensor}`` parameters with the wide Linear layers cast to ``dtype``.

    Every Linear layer but the last, not in ``keep``, with both widths
    ``>= min_features`` is cast (differentiably); LayerNorm keeps its dtype. Stacked
    (leading ``K``) or single parameters; ``dtype=None`` casts nothing.

    Examples:
        >>> net = PaperMLP(126, 36)
        >>> p = low_precision_params(stacked_mlp_plan(net),
        ...     dict(net.named_parameters()), torch.bfloat16)
        >>> [str(p[f"{i}.weight"].dtype) for i in (0, 1, 3, 6)]
        ['torch.bfloat16', 'torch.float32', 'torch.bfloat16', 'torch.float32']
        >>> mlp_forward(stacked_mlp_plan(net), p, torch.randn(4, 126)).dtype
        torch.float32
    """
    flat = _flat_getter(params)
    linears = [name for kind, name, _ in plan if kind == "linear"]
    out: dict[str, torch.Tensor] = {}
    for kind, name, _ in plan:
        if kind == "activation":
            continue
        weight, bias = flat(name, "weight"), flat(name, "bias")
        if (
            dtype is not None
            and kind == "linear"
            and name != linears[-1]
            and name not in keep
            and min(weight.shape[-2:]) >= min_features
        ):
            weight, bias = weight.to(dtype), bias.to(dtype)
        out[f"{name}.weight"], out[f"{name}.bias"] = weight, bias
    return out


def mlp_forward(plan, params, x: torch.Tensor) -> torch.Tensor:
    """Evaluate one MLP described by ``plan`` with unstacked ``params`` on ``x``
    ``[..., in]``.

    Each Linear / LayerNorm layer runs in the dtype of its parameters (``x`` is cast);
    activations in the dtype of their input.

    Examples:
        >>> net = PaperMLP(5, 2, num_cells=(8,))
        >>> x = torch.randn(3, 5)
        >>> torch.allclose(mlp_forward(stacked_mlp_plan(net),
        ...     dict(net.named_parameters()), x), net(x))
        True
    """
    flat = _flat_getter(params)
    for kind, name, fn in plan:
        if kind == "linear":
            weight = flat(name, "weight")
            if x.dtype != weight.dtype:
                x = x.to(weight.dtype)
            x = torch.nn.functional.linear(x, weight, flat(name, "bias"))
        elif kind == "layer_norm":
            weight = flat(name, "weight")
            if x.dtype != weight.dtype:
                x = x.to(weight.dtype)
            x = torch.nn.functional.layer_norm(
                x, x.shape[-1:], weight, flat(name, "bias"), fn
            )
        elif isinstance(fn, nn.LeakyReLU):
            # in place on a fresh temporary (LayerNorm / addmm backward do not need
            # their output)
            x = torch.nn.functional.leaky_relu(x, fn.negative_slope, inplace=True)
        else:
            x = fn(x)
    return x


def _flat_getter(params):
    if isinstance(params, dict):
        return lambda name, leaf: params[f"{name}.{leaf}"]
    return lambda name, leaf: params.get((name, leaf))
