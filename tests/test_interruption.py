"""An interruption keeps its identity through a tensordict ``to_module`` context (flowrl.interruption)."""

import pytest
import torch
from tensordict import TensorDict

from flowrl.interruption import interruption_behind, interruptions_kept


def _interrupted_inside_to_module(interruption: BaseException) -> None:
    net = torch.nn.Linear(2, 1)
    params = TensorDict.from_module(net).clone()
    with params.to_module(net):
        raise interruption


@pytest.mark.parametrize("interruption", [SystemExit(-1), KeyboardInterrupt()], ids=lambda e: type(e).__name__)
def test_an_interruption_inside_to_module_comes_out_as_itself(interruption):
    with pytest.raises(type(interruption)) as raised:
        with interruptions_kept():
            _interrupted_inside_to_module(interruption)
    assert raised.value is interruption


def test_an_ordinary_error_passes_unchanged():
    error = RuntimeError("a real failure")
    with pytest.raises(RuntimeError) as raised:
        with interruptions_kept():
            raise error
    assert raised.value is error


def test_an_error_raised_while_handling_an_ordinary_error_passes_unchanged():
    with pytest.raises(ValueError, match="second"):
        with interruptions_kept():
            try:
                raise KeyError("first")
            except KeyError:
                raise ValueError("second")


def test_interruption_behind_walks_the_context_chain():
    interruption = KeyboardInterrupt()
    middle = OSError("cleanup")
    middle.__context__ = interruption
    top = RuntimeError("more cleanup")
    top.__context__ = middle
    assert interruption_behind(top) is interruption
    assert interruption_behind(middle) is interruption
    assert interruption_behind(RuntimeError("alone")) is None
