"""One precision rule for every network flowrl runs: bf16 only where the CPU computes bf16 natively.

``resolve_precision("auto")`` is ``"bf16"`` (CPU bf16 autocast with channels-last tensors) on a CPU whose oneDNN
has native bf16 kernels (AVX512-BF16 or AMX) and ``"float32"`` everywhere else: without those units CPU autocast
emulates bf16 and runs a TinyFlowNet ~14x slower than float32 (bench/README.md, "TinyFlowNet inference and bf16");
on GPUs float32 is kept, as the authors ran. The perception CNN (``model.precision``), ``FlowTransform``, the
from-scratch flow agent, ``flowrl-flow-eval``, the flow-training validation and the benchmarks all resolve their
precision here.
"""

from __future__ import annotations

import contextlib

import torch

from flowrl.errors import UserValueError

PRECISIONS = ("float32", "bf16")
"""What a network can run in; ``"auto"`` resolves to one of them."""


def native_bf16(device: str | torch.device = "cpu") -> bool:
    """True on a CPU with native bf16 arithmetic (oneDNN's check for AVX512-BF16/AMX)."""
    return torch.device(device).type == "cpu" and bool(torch.ops.mkldnn._is_mkldnn_bf16_supported())


def precision_choice(name: str, device: str | torch.device = "cpu") -> tuple[str, str]:
    """``(precision, why)``: what ``name`` runs as on ``device`` and the reason, for logs and benchmark tables."""
    if name != "auto":
        if name not in PRECISIONS:
            raise UserValueError(f"unknown precision {name!r}; expected 'auto' or one of {list(PRECISIONS)}")
        return name, f"precision={name} was asked for"
    if torch.device(device).type != "cpu":
        return "float32", f"auto on {torch.device(device).type}: float32, as the authors ran"
    if native_bf16(device):
        return "bf16", "auto: this CPU has native bf16 units (AVX512-BF16/AMX), where bf16 autocast is faster"
    return "float32", "auto: this CPU has no native bf16 units (no AVX512-BF16/AMX), where bf16 is emulated and slower"


def resolve_precision(name: str, device: str | torch.device = "cpu") -> str:
    """``"auto"`` -> ``"bf16"`` on a CPU with native bf16 arithmetic, else ``"float32"``; others as they are."""
    return precision_choice(name, device)[0]


def memory_format(precision: str) -> torch.memory_format:
    """channels_last with bf16 (oneDNN's fast layout for bf16 convolutions), the default layout with float32."""
    return torch.channels_last if precision == "bf16" else torch.contiguous_format


def autocast(precision: str, device: str | torch.device = "cpu") -> contextlib.AbstractContextManager:
    """bf16 autocast on ``device`` for ``precision="bf16"``; a no-op for float32."""
    if precision == "bf16":
        return torch.autocast(torch.device(device).type, dtype=torch.bfloat16)
    return contextlib.nullcontext()
