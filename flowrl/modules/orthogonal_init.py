"""Orthogonal initialisation as the authors' a2c ``ortho_init`` does it.

The TF code flattens a conv kernel ``[kh, kw, Cin, Cout]`` to a ``(kh·kw·Cin, Cout)`` matrix, takes the
orthonormal factor of NumPy's SVD of a Gaussian matrix of that shape and scales it by the gain; biases start
at 0. PyTorch's ``nn.init.orthogonal_`` on a ``[Cout, Cin, kh, kw]`` weight flattens it to ``(Cout, Cin·kh·kw)``
and takes the sign-corrected Q factor of a Gaussian matrix, which is exactly Haar-distributed on the matrices
with orthonormal rows (or columns, whichever is fewer), times the gain. Transposing, and permuting the fan-in
coordinates ((kh, kw, Cin) against (Cin, kh, kw) order), are orthogonal maps under which that law is
invariant, so the two recipes agree **up to the sign of each singular vector**: LAPACK fixes those signs by a
deterministic convention, which makes the TF draw slightly non-Haar for matrices with few columns (for the
policy head's (64, 2) matrix the first entry of each column has mean -0.05 instead of 0, at std 0.125; at the
conv and middle-FC sizes no bias is measurable). With random signs the TF recipe has exactly PyTorch's law
(tests/modules/test_cnns.py). The difference is a sign convention at 0.01 gain and plays no role in training.
The same holds for the LSTM: TF's Wx ``(in, 4H)`` and Wh ``(H, 4H)`` in gate order (i, f, o, g) are the
transposes of PyTorch's ``weight_ih [4H, in]`` / ``weight_hh [4H, H]`` in order (i, f, g, o); reordering gate
blocks permutes rows, which leaves the law unchanged.
"""

from __future__ import annotations

import math

import torch
from torch import nn

SQRT2 = math.sqrt(2.0)
"""The gain of every perception conv, the state FC and the middle FC."""


def orthogonal_init_(module: nn.Module, gain: float, generator: torch.Generator | None = None) -> nn.Module:
    """Orthogonal weights scaled by ``gain`` and zero biases for a ``Linear``, ``Conv2d`` or ``LSTM``; returns it.

    For an ``nn.LSTM`` every input-to-hidden and hidden-to-hidden matrix gets the gain and every bias is zeroed
    (PyTorch has two biases where TF has one, both 0: the sum is the TF bias).
    """
    if gain <= 0:
        raise ValueError(f"orthogonal_init_ needs a positive gain, got {gain!r}")
    if isinstance(module, (nn.Linear, nn.Conv2d)):
        nn.init.orthogonal_(module.weight, gain=gain, generator=generator)
        if module.bias is not None:
            nn.init.zeros_(module.bias)
    elif isinstance(module, nn.LSTM):
        for name, param in module.named_parameters():
            if name.startswith("weight_"):
                nn.init.orthogonal_(param, gain=gain, generator=generator)
            else:
                nn.init.zeros_(param)
    else:
        raise TypeError(f"orthogonal_init_ handles nn.Linear, nn.Conv2d and nn.LSTM, got {type(module).__name__}")
    return module
