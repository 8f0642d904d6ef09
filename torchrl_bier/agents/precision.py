"""Does this device run bfloat16 matmuls fast? (``SACAgentConfig.precision="bf16"`` asks it.)

Native bf16: a CUDA GPU with bf16 support, or a CPU with AMX tiles; elsewhere
:func:`make_sac_agent <torchrl_bier.agents.sac.make_sac_agent>` warns
(:class:`SlowPrecisionWarning`; :guide:`docs/design-notes.md#agents-sac`).

Examples:
    >>> from torchrl_bier.agents.precision import bf16_matmul_is_fast
    >>> fast, reason = bf16_matmul_is_fast("cpu")
    >>> isinstance(fast, bool) and isinstance(reason, str)
    True
"""

from __future__ import annotations

import warnings

import torch

__all__ = ["SlowPrecisionWarning", "bf16_matmul_is_fast", "warn_if_slow_precision"]


class SlowPrecisionWarning(UserWarning):
    """The requested precision runs slower than fp32 on this device."""


def _cpu_has_amx() -> bool:
    return bool(torch.cpu.get_capabilities().get("amx_tile", False))


def bf16_matmul_is_fast(device: torch.device | str) -> tuple[bool, str]:
    """``(fast, reason)``: whether bf16 matmuls are native on ``device``, and why (for messages)."""
    device = torch.device(device)
    if device.type == "cuda":
        ok = torch.cuda.is_available() and torch.cuda.is_bf16_supported()
        return (
            ok,
            "CUDA device with bf16 support"
            if ok
            else "CUDA device without bf16 support",
        )
    if device.type == "cpu":
        capability = torch.backends.cpu.get_cpu_capability()
        if _cpu_has_amx():
            return True, f"CPU with AMX tiles ({capability})"
        return (
            False,
            f"CPU without AMX tiles (vector capability {capability}): bf16 matmuls are emulated",
        )
    return False, f"{device.type} device: bf16 speed unknown"


def warn_if_slow_precision(precision: str, device: torch.device | str) -> None:
    """Warns when ``precision="bf16"`` would run slower than fp32 on ``device``; nothing otherwise.

    Examples:
        >>> warn_if_slow_precision("fp32", "cpu")  # never warns
    """
    if precision != "bf16":
        return
    fast, reason = bf16_matmul_is_fast(device)
    if not fast:
        warnings.warn(
            f"precision='bf16' on this {reason}; it is slower than fp32 here (measured "
            "5.9x slower on an "
            "AVX2-only CPU, docs/benchmarks.md). Use agent.precision=fp32, or a CPU "
            "with AMX / a bf16 GPU.",
            SlowPrecisionWarning,
            stacklevel=3,
        )
