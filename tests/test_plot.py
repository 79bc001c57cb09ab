"""flowrl-plot on fake sweep directories with known curves: table numbers, figures written, clear errors."""

import math
import re
import subprocess
import sys

import numpy as np
import pytest
from omegaconf import OmegaConf
from PIL import Image

from flowrl.plot import plot_sweep
from flowrl.plotting.aggregate import final_score, seed_curve, trailing_mean, window_mean
from flowrl.plotting.runs import Condition, Run, SweepError


def base_config(env="chaser2d", inp="image", model="nature", seed=0, **top):
    """A minimal flowrl-train job config (what Hydra saves in .hydra/config.yaml), with ``top`` keys replaced."""
    cfg = {"env": {"name": env, "frame_gap": 1, "kwargs": {}}, "input": {"name": inp, "transforms": []},
           "model": {"perception": model}, "ppo": {"num_envs": 8, "lr": 1e-4}, "seed": seed,
           "total_frames": 10_000, "eval": {"every_frames": 5000, "episodes": 4, "video": True},
           "run_name": "${env.name}-${input.name}-s${seed}", "resume": False, "device": "cpu"}
    cfg.update(top)
    return cfg


def write_run(root, name, config, steps, values, experiment=None, metric="train/score"):
    """A run directory as flowrl-train leaves it: Hydra's saved configs and the metric's CSV rows."""
    run = root / name
    (run / ".hydra").mkdir(parents=True)
    OmegaConf.save(OmegaConf.create(config), run / ".hydra" / "config.yaml")
    choices = {"experiment": experiment} if experiment else {}
    OmegaConf.save(OmegaConf.create({"hydra": {"runtime": {"choices": choices}}}), run / ".hydra" / "hydra.yaml")
    csv_path = run / "logs" / "scalars" / f"{metric}.csv"
    csv_path.parent.mkdir(parents=True)
    csv_path.write_text("".join(f"{s},{v}\n" for s, v in zip(steps, values)))
    return run


def table_cells(markdown: str, row_title: str) -> dict[str, str]:
    """The cells of the Markdown table row that starts with ``row_title``, keyed by the header."""
    lines = [line for line in markdown.splitlines() if line.startswith("|")]
    header = [c.strip() for c in lines[0].strip("|").split("|")]
    for line in lines[2:]:
        cells = [c.strip() for c in line.strip("|").split("|")]
        if cells[0] == row_title:
            return dict(zip(header, cells))
    raise AssertionError(f"no row {row_title!r} in\n{markdown}")


def assert_png(path, min_side=200):
    with Image.open(path) as image:
        assert image.format == "PNG" and min(image.size) >= min_side


STEPS = np.arange(0, 10_001, 1000)


@pytest.fixture
def two_inputs(tmp_path):
    """Chaser2d, image (flat scores 1, 2, 3 over seeds) and diff (flat 4, 6, 8); Catcher2d image (flat 5)."""
    sweep = tmp_path / "sweep"
    for seed, (low, high) in enumerate([(1, 4), (2, 6), (3, 8)]):
        write_run(sweep, f"a-{seed}", base_config(inp="image", seed=seed), STEPS, np.full(STEPS.shape, low),
                  "fig5_dynamic")
        write_run(sweep, f"b-{seed}", base_config(inp="diff", seed=seed), STEPS, np.full(STEPS.shape, high),
                  "fig5_dynamic")
    write_run(sweep, "c-0", base_config(env="catcher2d"), STEPS, np.full(STEPS.shape, 5.0), "fig5_dynamic")
    return sweep


def test_table_holds_mean_std_and_seed_count_per_task_and_input(two_inputs, tmp_path):
    paths = plot_sweep(two_inputs, out=tmp_path / "plots", smooth=1)
    assert [p.name for p in paths] == ["fig5_dynamic.png", "fig5_dynamic.md"]
    assert_png(paths[0])
    markdown = paths[1].read_text()
    # mean and sample std of (1, 2, 3) = 2 ± 1 and of (4, 6, 8) = 6 ± 2; one seed has no std
    assert table_cells(markdown, "2D Chaser") == {"task": "2D Chaser", "Image": "2.00 ± 1.00 (3)",
                                                   "Image difference": "6.00 ± 2.00 (3)", "frames": "10,000"}
    assert table_cells(markdown, "2D Catcher")["Image"] == "5.00 (1)"
    assert table_cells(markdown, "2D Catcher")["Image difference"] == "–"
    # the figure's order: 2D Chaser before 2D Catcher, Image before Image difference
    assert markdown.index("| 2D Chaser") < markdown.index("| 2D Catcher")


def test_default_output_is_inside_the_sweep(two_inputs):
    paths = plot_sweep(two_inputs, figure="sweep")
    assert {p.parent for p in paths} == {two_inputs / "plots"}
    assert [p.name for p in paths] == ["sweep.png", "sweep.md"]


def test_final_score_is_the_time_average_over_the_last_window():
    run = Run(path=None, condition=Condition("chaser2d", "image", "nature"), seed=0, experiment=None, config={},
              steps=STEPS.astype(float), values=STEPS / 1000.0)  # the score grows as frames / 1000
    assert final_score([run], window=0.1).per_seed == pytest.approx((9.5,))  # mean of 9..10
    assert final_score([run], window=0.5).per_seed == pytest.approx((7.5,))  # mean of 5..10
    assert final_score([run], window=0.0).per_seed == pytest.approx((10.0,))
    # the curve is linear between logged points (0, 0), (2, 4), (4, 16): 2 at 1, 10 at 3, so over [1, 3] the
    # area is (2 + 4) / 2 + (4 + 10) / 2 = 10 and the mean 5
    assert window_mean(np.array([0.0, 2.0, 4.0]), np.array([0.0, 4.0, 16.0]), 1.0, 3.0) == pytest.approx(5.0)


def test_seeds_logged_at_different_frames_share_one_grid():
    seed0 = Run(None, Condition("chaser2d", "image", "nature"), 0, None, {}, np.array([0.0, 100, 200]),
                np.array([0.0, 10, 20]))
    seed1 = Run(None, Condition("chaser2d", "image", "nature"), 1, None, {}, np.array([50.0, 150, 250]),
                np.array([7.0, 17, 27]))  # the same slope, 2 higher
    curve = seed_curve([seed0, seed1], points=4, smooth=1)
    np.testing.assert_allclose(curve.frames, [50, 100, 150, 200])  # only frames both seeds cover
    np.testing.assert_allclose(curve.mean, curve.frames / 10 + 1)
    np.testing.assert_allclose(curve.std, math.sqrt(2))  # sample std of (x, x + 2)
    assert curve.seeds == (0, 1)


def test_trailing_mean_by_hand():
    np.testing.assert_allclose(trailing_mean(np.array([1.0, 2, 3, 4]), 2), [1, 1.5, 2.5, 3.5])
    np.testing.assert_allclose(trailing_mean(np.array([1.0, 2, 3, 4]), 1), [1, 2, 3, 4])
    with pytest.raises(ValueError, match="smoothing window must be >= 1"):
        trailing_mean(np.array([1.0]), 0)


def fig6_config(compose_train, speed, inp, seed):
    """The job config Fig. 6's commands compose (speed 0.25 with frame gap 2), as Hydra saves it."""
    gap = ["env.frame_gap=2"] if speed == 0.25 else []
    cfg = compose_train("experiment=fig6_speed", f"env.kwargs.target_velocity={speed}", f"input={inp}",
                        f"seed={seed}", *gap)
    return OmegaConf.to_container(cfg, resolve=False)


def test_fig6_scores_relative_to_flow_against_speed(compose_train, tmp_path):
    finals = {(0.25, "flow"): (4, 6), (0.25, "stack"): (3, 5), (0.5, "flow"): (10, 10), (0.5, "stack"): (5, 7)}
    for (speed, inp), scores in finals.items():
        for seed, score in enumerate(scores):
            write_run(tmp_path / "sweep", f"{speed}-{inp}-{seed}", fig6_config(compose_train, speed, inp, seed),
                      STEPS, np.full(STEPS.shape, float(score)), "fig6_speed")
    paths = plot_sweep(tmp_path / "sweep", out=tmp_path / "plots", smooth=1)
    assert [p.name for p in paths] == ["fig6_speed.png", "fig6_speed_relative.png", "fig6_speed.md"]
    assert_png(paths[1])
    markdown = paths[2].read_text()
    relative = markdown[markdown.index("## Final score relative to Flow"):]
    # stack / flow: 4 / 5 = 0.8 with std sqrt(2) / 5; 6 / 10 = 0.6 with std sqrt(2) / 10
    assert table_cells(relative, "2D Catcher, speed 0.25 m/s")["Image stack"] == "0.80 ± 0.28"
    assert table_cells(relative, "2D Catcher, speed 0.5 m/s")["Image stack"] == "0.60 ± 0.14"
    assert table_cells(markdown, "2D Catcher, speed 0.25 m/s")["Flow"] == "5.00 ± 1.41 (2)"


def test_fig6_without_its_reference_still_draws_the_curves(compose_train, tmp_path, caplog):
    for seed in range(2):
        write_run(tmp_path, f"stack-{seed}", fig6_config(compose_train, 0.5, "stack", seed), STEPS,
                  np.full(STEPS.shape, 1.0), "fig6_speed")
    paths = plot_sweep(tmp_path, out=tmp_path / "plots")
    assert [p.name for p in paths] == ["fig6_speed.png", "fig6_speed.md"]
    assert "reference input 'flow' has no runs" in caplog.text
    with pytest.raises(SweepError, match="reference input 'flow' has no runs"):
        plot_sweep(tmp_path, out=tmp_path / "plots", reference="flow")


def test_models_are_named_when_the_directory_has_several(tmp_path):
    for seed in range(2):
        write_run(tmp_path, f"flow-{seed}", base_config(inp="flow", seed=seed), STEPS, np.ones(STEPS.shape),
                  "fig7_scratch")
        write_run(tmp_path, f"res-{seed}", base_config(inp="stack", model="residual", seed=seed), STEPS,
                  np.full(STEPS.shape, 3.0), "fig7_scratch")
        write_run(tmp_path, f"stack-{seed}", base_config(inp="stack", seed=seed), STEPS, np.full(STEPS.shape, 2.0),
                  "fig7_scratch")
    markdown = plot_sweep(tmp_path, out=tmp_path / "plots")[-1].read_text()
    assert table_cells(markdown, "2D Chaser") == {
        "task": "2D Chaser", "Pretrained TinyFlowNet": "1.00 ± 0.00 (2)", "ResNet, image stack": "3.00 ± 0.00 (2)",
        "Image stack (Nature CNN)": "2.00 ± 0.00 (2)", "frames": "10,000"}


def test_default_speed_and_set_speeds_are_separate_panels(tmp_path):
    fast = base_config(env="catcher2d", seed=0)
    fast["env"]["kwargs"] = {"target_velocity": 0.5}
    write_run(tmp_path, "fast", fast, STEPS, np.full(STEPS.shape, 1.0))
    write_run(tmp_path, "default", base_config(env="catcher2d", seed=0), STEPS, np.full(STEPS.shape, 2.0))
    markdown = plot_sweep(tmp_path, out=tmp_path / "plots")[-1].read_text()
    assert table_cells(markdown, "2D Catcher")["Image"] == "2.00 (1)"
    assert table_cells(markdown, "2D Catcher, speed 0.5 m/s")["Image"] == "1.00 (1)"
    assert markdown.index("| 2D Catcher |") < markdown.index("| 2D Catcher, speed 0.5 m/s |")


def test_seeds_that_stopped_early_are_compared_where_all_reached(tmp_path):
    write_run(tmp_path, "s0", base_config(seed=0), STEPS, STEPS / 1000.0)
    write_run(tmp_path, "s1", base_config(seed=1), STEPS[:6], STEPS[:6] / 1000.0)  # still at 5000 frames
    markdown = plot_sweep(tmp_path, out=tmp_path / "plots", final_window=0.0)[-1].read_text()
    assert table_cells(markdown, "2D Chaser") == {"task": "2D Chaser", "Image": "5.00 ± 0.00 (2)",
                                                   "frames": "5,000"}


def test_runs_without_the_metric_yet_are_left_out(tmp_path, caplog):
    write_run(tmp_path, "done", base_config(seed=0), STEPS, np.full(STEPS.shape, 2.0))
    write_run(tmp_path, "new", base_config(seed=1), [], [])
    markdown = plot_sweep(tmp_path, out=tmp_path / "plots")[-1].read_text()
    assert table_cells(markdown, "2D Chaser")["Image"] == "2.00 (1)"
    assert "1 of 2 runs have not logged train/score yet" in caplog.text


def test_empty_or_missing_directory_is_a_clear_error(tmp_path):
    with pytest.raises(SweepError, match="is not a directory"):
        plot_sweep(tmp_path / "nowhere")
    with pytest.raises(SweepError, match="no runs under .*expected flowrl-train run directories"):
        plot_sweep(tmp_path)
    write_run(tmp_path, "r", base_config(), STEPS, STEPS, metric="train/return")
    with pytest.raises(SweepError, match="none of the 1 runs .* has logged 'train/score'"):
        plot_sweep(tmp_path)


def test_mixed_directory_names_the_key_that_differs(tmp_path):
    write_run(tmp_path, "long", base_config(seed=0), STEPS, STEPS)
    write_run(tmp_path, "short", base_config(seed=1, total_frames=4096), STEPS, STEPS)
    with pytest.raises(SweepError, match=r"mixed directory: runs disagree on total_frames \(10000 in .*4096 in"):
        plot_sweep(tmp_path)
    assert plot_sweep(tmp_path, out=tmp_path / "plots", ignore=["total_frames"])[-1].exists()


def test_mixed_directory_across_conditions_names_the_ppo_key(tmp_path):
    write_run(tmp_path, "a", base_config(inp="image"), STEPS, STEPS)
    write_run(tmp_path, "b", base_config(inp="diff", ppo={"num_envs": 8, "lr": 3e-4}), STEPS, STEPS)
    with pytest.raises(SweepError, match="runs disagree on ppo.lr"):
        plot_sweep(tmp_path)


def test_condition_settings_may_differ_between_conditions_but_not_between_seeds(tmp_path):
    gap2 = base_config(env="catcher2d", seed=0)
    gap2["env"]["frame_gap"] = 2
    write_run(tmp_path, "a", base_config(env="chaser2d"), STEPS, STEPS)  # another task, another frame gap: fine
    write_run(tmp_path, "b", gap2, STEPS, STEPS)
    assert plot_sweep(tmp_path, out=tmp_path / "plots")[-1].exists()
    write_run(tmp_path, "c", base_config(env="catcher2d", seed=1), STEPS, STEPS)  # a seed with gap 1
    with pytest.raises(SweepError, match="seeds of catcher2d/image/nature runs disagree on env.frame_gap"):
        plot_sweep(tmp_path)


def test_a_setting_derived_from_the_condition_may_differ_between_conditions(tmp_path):
    # The figure sweeps set the value loss from the input: the LSTM's own, per-sample for every other input.
    derived = "${oc.select:input.figure_value_loss,per_sample}"

    def config(inp, seed, lstm_loss=None):
        cfg = base_config(inp=inp, seed=seed, ppo={"num_envs": 8, "lr": 1e-4, "value_loss": derived})
        if lstm_loss is not None:
            cfg["input"]["figure_value_loss"] = lstm_loss
        return cfg

    for seed in range(2):
        write_run(tmp_path, f"image-{seed}", config("image", seed), STEPS, np.full(STEPS.shape, 1.0))
        write_run(tmp_path, f"lstm-{seed}", config("lstm", seed, "all_pairs"), STEPS, np.full(STEPS.shape, 2.0))
    markdown = plot_sweep(tmp_path, out=tmp_path / "plots")[-1].read_text()
    assert table_cells(markdown, "2D Chaser")["Image"] == "1.00 ± 0.00 (2)"
    # Two seeds of one condition that resolve it differently are still refused.
    write_run(tmp_path, "lstm-2", config("lstm", 2, "per_sample"), STEPS, np.full(STEPS.shape, 2.0))
    with pytest.raises(SweepError, match="seeds of chaser2d/lstm/nature runs disagree on input.figure_value_loss"):
        plot_sweep(tmp_path)


def test_a_derived_setting_set_by_hand_in_one_run_is_still_refused(tmp_path):
    derived = "${oc.select:input.figure_value_loss,per_sample}"
    write_run(tmp_path, "image", base_config(inp="image", ppo={"num_envs": 8, "lr": 1e-4, "value_loss": derived}),
              STEPS, STEPS)
    write_run(tmp_path, "lstm", base_config(inp="lstm", ppo={"num_envs": 8, "lr": 1e-4, "value_loss": "all_pairs"}),
              STEPS, STEPS)
    with pytest.raises(SweepError, match="runs disagree on ppo.value_loss"):
        plot_sweep(tmp_path)


def test_a_sweep_copied_twice_is_an_error(tmp_path):
    write_run(tmp_path, "one/chaser2d-image-s0", base_config(), STEPS, STEPS)
    write_run(tmp_path, "two/chaser2d-image-s0", base_config(), STEPS, STEPS)
    with pytest.raises(SweepError, match="are both seed 0 of chaser2d/image/nature"):
        plot_sweep(tmp_path)


def test_a_log_with_repeated_steps_is_an_error(tmp_path):
    write_run(tmp_path, "r", base_config(), [1024, 2048, 1024, 2048], [1, 2, 3, 4])
    with pytest.raises(SweepError, match="steps are not increasing .*resume=true"):
        plot_sweep(tmp_path)


def test_a_foreign_hydra_run_is_an_error(tmp_path):
    write_run(tmp_path, "flow", {"task": "chaser2d", "steps": 4000}, STEPS, STEPS)
    with pytest.raises(SweepError, match="has no env.name, input.name, model.perception, seed"):
        plot_sweep(tmp_path)


def test_unknown_figure_and_bad_options_are_clear_errors(two_inputs):
    expected = r"unknown figure 'fig9'; expected one of \['cpu_repro', 'decisive', 'decisive_pilot', 'decisive_pilot_fast', 'fig3"
    with pytest.raises(SweepError, match=expected):
        plot_sweep(two_inputs, figure="fig9")
    with pytest.raises(ValueError, match="final_window must be a fraction"):
        plot_sweep(two_inputs, final_window=2.0)
    with pytest.raises(SweepError, match="no run under .* sets env.kwargs.target_velocity"):
        plot_sweep(two_inputs, reference="flow")


def test_command_line(two_inputs, tmp_path):
    out = subprocess.run([sys.executable, "-m", "flowrl.plot", f"sweep_dir={two_inputs}", f"out={tmp_path / 'o'}",
                          "smooth=1"], capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.split() == [str(tmp_path / "o" / "fig5_dynamic.png"), str(tmp_path / "o" / "fig5_dynamic.md")]
    assert table_cells((tmp_path / "o" / "fig5_dynamic.md").read_text(), "2D Chaser")["Image"] == "2.00 ± 1.00 (3)"
    assert "fig5_dynamic: no runs for catcher3d, keepup3d, input=stack model=nature" in out.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o", "sweep"]  # no Hydra outputs/ or log file


def test_command_line_error_is_one_line(tmp_path):
    out = subprocess.run([sys.executable, "-m", "flowrl.plot", f"sweep_dir={tmp_path}"], capture_output=True,
                         text=True, timeout=300, cwd=tmp_path)
    assert out.returncode == 2  # a usage error, as every flowrl command reports one
    assert re.fullmatch(r"flowrl-plot: error: no runs under \S+: expected .*\n", out.stderr)


@pytest.mark.parametrize("panels", [1, 3])
def test_a_long_figure_title_stays_inside_the_figure(panels):
    """The title is wrapped to the figure's width: its drawn extent lies within the figure, and no word is lost."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from flowrl.plotting.draw import PANEL_INCHES, fit_title

    title = "The decisive comparison: Chaser2d, seeds 10-14 (docs/results/decisive/final/), " * 2
    fig = Figure(figsize=(PANEL_INCHES[0] * panels, PANEL_INCHES[1] + 0.9), layout="constrained")
    fig.subplots(1, panels)
    fitted = fit_title(title, fig.get_figwidth())
    text = fig.suptitle(fitted)
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    extent, figure = text.get_window_extent(canvas.get_renderer()), fig.bbox
    assert figure.x0 <= extent.x0 and extent.x1 <= figure.x1
    assert fitted.split() == title.split() and (panels == 3 or "\n" in fitted)


@pytest.mark.parametrize("panels, labels", [
    (1, ["Image", "Image stack", "Image difference", "Flow, ground truth", "LSTM", "LSTM, per-sample value loss"]),
    (3, ["Image", "Image stack", "Image difference"]),
])
def test_the_legend_fits_the_figure_and_keeps_its_columns_where_they_fit(panels, labels):
    """Long labels on a one-panel figure: fewer columns, every entry inside the figure. Short labels on three
    panels: all in one row, as asked."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from flowrl.plotting.draw import PANEL_INCHES, fit_legend

    fig = Figure(figsize=(PANEL_INCHES[0] * panels, PANEL_INCHES[1] + 0.9), layout="constrained")
    axes = fig.subplots(1, panels, squeeze=False).ravel()
    handles = [axes[0].plot([0, 1], [i, i])[0] for i in range(len(labels))]
    legend = fit_legend(fig, handles, labels, columns=len(labels) if panels == 3 else 2)
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    renderer, figure = canvas.get_renderer(), fig.bbox
    texts = legend.get_texts()
    assert [t.get_text() for t in texts] == labels and len(fig.legends) == 1
    for text in texts:
        extent = text.get_window_extent(renderer)
        assert figure.x0 <= extent.x0 and extent.x1 <= figure.x1, text.get_text()
    rows = {round(t.get_window_extent(renderer).y0) for t in texts}
    assert len(rows) == (1 if panels == 3 else len(labels))


def test_a_legend_of_many_rows_makes_the_figure_taller_not_the_panels_shorter():
    """Six one-column rows against three: the panel keeps its height (within 3%), the figure grows."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from flowrl.plotting.draw import LEGEND_ROWS, PANEL_INCHES, fit_legend

    def panel_and_figure_height(entries: int) -> tuple[float, float]:
        fig = Figure(figsize=(PANEL_INCHES[0], PANEL_INCHES[1] + 0.9), layout="constrained")
        ax = fig.subplots()
        fig.suptitle("a title")
        handles = [ax.plot([0, 1], [i, i])[0] for i in range(entries)]
        fit_legend(fig, handles, [f"condition {i}" for i in range(entries)], columns=1)
        canvas = FigureCanvasAgg(fig)
        canvas.draw()
        return ax.get_window_extent(canvas.get_renderer()).height, fig.get_figheight()

    short_panel, short_figure = panel_and_figure_height(LEGEND_ROWS)
    long_panel, long_figure = panel_and_figure_height(2 * LEGEND_ROWS)
    assert long_panel == pytest.approx(short_panel, rel=0.03)
    assert long_figure > short_figure == PANEL_INCHES[1] + 0.9
