"""``flowrl-flow-eval``: a TinyFlowNet's EPE on a dataset's held-out pairs, beside the zero-flow baseline, with pictures.

Writes ``metrics.json`` and ``pair_<i>.png`` panels (frames, the paper's red/blue difference image, then the
prediction's and the teacher's flow as colour wheel and red/blue, one row per camera view).

Example:
    flowrl-flow-eval checkpoint=outputs/flow/chaser2d/tinyflownet.pt dataset=data/flow/chaser2d_gt.h5
"""

from __future__ import annotations

import json
from pathlib import Path

from flowrl.config import FLOW_CONFIG_DIR, refuse_unknown_choices, require_config_dir
from flowrl.config_check import check_flow_eval_config
from flowrl.errors import report_user_errors
from flowrl.flow.dataset import load_pairs
from flowrl.flow.train_flow import evaluate, predict_flow
from flowrl.flow.visualize import save_flow_panel
from flowrl.modules.precision import precision_choice
from flowrl.modules.tinyflownet import load_tinyflownet


def evaluate_checkpoint(checkpoint: str | Path, dataset: str | Path, out_dir: str | Path, split: str = "val",
                        panels: int = 4, max_flow: float | None = None, precision: str = "auto") -> dict[str, float]:
    """Returns and saves the metrics of ``checkpoint`` on ``split`` of ``dataset``; writes ``panels`` PNGs.

    ``max_flow`` leaves out the pairs across a teleport, as training does (``load_pairs``). ``precision`` is the
    net's arithmetic, resolved as ``FlowTransform`` resolves it (``"auto"``: bf16 only on a CPU with native bf16
    units), so the metrics are those of the flow an agent gets; ``metrics["precision"]`` says what ran and why.
    """
    out_dir = Path(out_dir)
    data = load_pairs(dataset, split=split, max_flow=max_flow)
    net, task, _ = load_tinyflownet(checkpoint, expected_task=data.meta.task, expected_in_channels=data.pairs.shape[1])
    precision, why = precision_choice(precision)
    out_dir.mkdir(parents=True, exist_ok=True)  # only once both inputs loaded: a refused command leaves nothing
    metrics = {"task": task, "split": split, "pairs": len(data), "dropped_pairs": data.dropped, "max_flow": max_flow,
               "precision": precision, "precision_reason": why, **evaluate(net, data, precision=precision)}
    (out_dir / "metrics.json").write_text(json.dumps(metrics, indent=2))
    moving = (data.flow.norm(dim=1) > 0.1).flatten(1).sum(1) if data.flow.shape[1] == 2 else \
        (data.flow.abs() > 0.1).flatten(1).sum(1)
    channels = data.pairs.shape[1] // 2
    for rank, i in enumerate(moving.argsort(descending=True)[:panels].tolist()):
        pair = data.pairs[i]
        flow = predict_flow(net, pair[None], precision)[0]
        for view in range(channels // 3):
            prev, cur = pair[3 * view:3 * view + 3], pair[channels + 3 * view:channels + 3 * view + 3]
            target = data.flow[i, 2 * view:2 * view + 2]
            save_flow_panel(out_dir / f"pair_{rank}_view{view}.png", prev, cur,
                            [flow[2 * view:2 * view + 2], target], max_magnitude=float(target.norm(dim=0).max()))
    return metrics


def main() -> None:
    import hydra

    refuse_unknown_choices("flowrl-flow-eval", FLOW_CONFIG_DIR)

    @hydra.main(config_path=str(require_config_dir(FLOW_CONFIG_DIR)), config_name="flow_eval", version_base="1.3")
    @report_user_errors("flowrl-flow-eval")
    def run(cfg) -> None:
        check_flow_eval_config(cfg)
        metrics = evaluate_checkpoint(cfg.checkpoint, cfg.dataset, cfg.out_dir, cfg.split, cfg.panels, cfg.max_flow,
                                      cfg.precision)
        print(json.dumps(metrics, indent=2))

    run()


if __name__ == "__main__":
    main()
