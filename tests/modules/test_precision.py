"""One precision rule for every TinyFlowNet and CNN: bf16 + channels-last only where the CPU has native bf16.

Both branches run on any CPU: the capability check is monkeypatched, and forward hooks record the dtype and memory
format the first convolution actually computes in.
"""

import pytest
import torch
from hydra.utils import instantiate

import flowrl.modules.precision as precision_module
from flowrl.flow.train_flow import predict_flow
from flowrl.modules import TinyFlowNet
from flowrl.modules.nature_cnn import NatureCNN
from flowrl.modules.precision import precision_choice, resolve_precision
from flowrl.modules.trunk import ActorCriticTrunk
from flowrl.transforms import FlowTransform

BRANCHES = [(True, "bf16", torch.bfloat16), (False, "float32", torch.float32)]


@pytest.fixture
def cpu_has_bf16(monkeypatch):
    """``cpu_has_bf16(flag)`` makes the capability check answer ``flag``."""
    def set_flag(flag: bool):
        monkeypatch.setattr(torch.ops.mkldnn, "_is_mkldnn_bf16_supported", lambda: flag)
    return set_flag


def _first_conv_records(net: torch.nn.Module) -> list[tuple[torch.dtype, bool]]:
    """(output dtype, input is channels-last) of the first Conv2d at every call."""
    records = []
    conv = next(m for m in net.modules() if isinstance(m, torch.nn.Conv2d))

    def hook(module, args, out):
        x = args[0]
        records.append((out.dtype, x.dim() == 4 and x.is_contiguous(memory_format=torch.channels_last)
                        and not x.is_contiguous()))
    conv.register_forward_hook(hook)
    return records


def test_the_rule_follows_the_capability_and_the_device(cpu_has_bf16):
    cpu_has_bf16(True)
    assert precision_choice("auto")[0] == "bf16" and "has native bf16" in precision_choice("auto")[1]
    assert resolve_precision("auto", "cuda") == "float32"
    cpu_has_bf16(False)
    assert precision_choice("auto") == ("float32", precision_choice("auto")[1])
    assert "no native bf16" in precision_choice("auto")[1]
    assert resolve_precision("bf16") == "bf16" and resolve_precision("float32") == "float32"  # asked for: kept
    with pytest.raises(ValueError, match="unknown precision 'fp16'; expected 'auto'"):
        resolve_precision("fp16")


@pytest.mark.parametrize("native, expected, dtype", BRANCHES)
def test_flow_transform_auto_runs_what_the_cpu_is_fast_at(cpu_has_bf16, native, expected, dtype):
    cpu_has_bf16(native)
    net = TinyFlowNet(6, generator=torch.Generator().manual_seed(0))
    records = _first_conv_records(net)
    t = FlowTransform(net)
    pair = torch.rand(2, 6, 16, 16, generator=torch.Generator().manual_seed(1))
    flow = t.predict(pair)
    assert t.precision == expected and t.channels_last == native
    assert records == [(dtype, native)]
    assert flow.dtype == torch.float32
    reference = TinyFlowNet(6, generator=torch.Generator().manual_seed(0)).eval()
    with torch.no_grad(), torch.autocast("cpu", dtype=torch.bfloat16, enabled=native):
        expect = reference(pair)[0].float()
    torch.testing.assert_close(flow, expect, rtol=2e-2 if native else 1e-5, atol=1e-3 if native else 1e-6)


@pytest.mark.parametrize("native, expected, dtype", BRANCHES)
def test_flow_input_configs_resolve_the_same_way(cpu_has_bf16, compose_train, native, expected, dtype):
    cpu_has_bf16(native)
    for name in ("flow", "segmentation", "vector_flow"):
        cfg = compose_train(f"input={name}")
        node = next(t for t in cfg.input.transforms if t._target_.endswith("FlowTransform"))
        assert node.precision == "auto"
        assert instantiate(node, task=None, flownet=TinyFlowNet(6)).precision == expected


@pytest.mark.parametrize("native, expected, dtype", BRANCHES)
def test_from_scratch_flow_net_runs_in_the_trunks_precision(cpu_has_bf16, native, expected, dtype):
    cpu_has_bf16(native)
    flow_net = TinyFlowNet(6, generator=torch.Generator().manual_seed(0))
    records = _first_conv_records(flow_net)
    trunk = ActorCriticTrunk(NatureCNN(5), 3136, image_scales=[1 / 255], state_dim=2, flow_net=flow_net,
                             precision=resolve_precision("auto"))
    frames = torch.randint(0, 256, (3, 3, 84, 84), dtype=torch.uint8, generator=torch.Generator().manual_seed(2))
    out = trunk(frames, frames, frames, torch.zeros(3, 2))
    assert records == [(dtype, native)] and out.dtype == torch.float32
    assert next(flow_net.parameters()).dtype == torch.float32  # checkpoints do not depend on it


@pytest.mark.parametrize("native, expected, dtype", BRANCHES)
def test_flow_eval_and_validation_predict_in_the_resolved_precision(cpu_has_bf16, native, expected, dtype):
    cpu_has_bf16(native)
    net = TinyFlowNet(6, generator=torch.Generator().manual_seed(0)).eval()
    records = _first_conv_records(net)
    pairs = torch.randint(0, 256, (2, 6, 16, 16), dtype=torch.uint8, generator=torch.Generator().manual_seed(3))
    flow = predict_flow(net, pairs, resolve_precision("auto"))
    assert records == [(dtype, native)] and flow.dtype == torch.float32 and flow.is_contiguous()
