"""RunLogger's resume trim: rows past the checkpoint go, the rest survive a kill at any moment of the rewrite."""

import signal
import subprocess
import sys
import textwrap

from flowrl.run_logger import RunLogger

METRIC = "train/return"


def logged_run(tmp_path):
    logger = RunLogger(tmp_path, "logs")
    for step, value in ((64, 1.0), (128, 2.5), (192, -3.0)):
        logger.log_metrics({METRIC: value, "loss/loss_critic": value / 2}, step)
    return logger


def test_resume_trims_rows_past_the_checkpoint_and_creates_no_empty_folders(tmp_path):
    logged_run(tmp_path)
    RunLogger(tmp_path, "logs").resume_from(128)
    assert RunLogger(tmp_path, "logs").read_scalar(METRIC) == [(64, 1.0), (128, 2.5)]
    assert sorted(p.name for p in (tmp_path / "logs").iterdir()) == ["scalars"]  # no empty texts/ or videos/
    assert not list(tmp_path.rglob("*.tmp"))


def test_a_resumed_run_writes_the_same_bytes_as_an_uninterrupted_one(tmp_path):
    """The trim rewrites kept rows in TorchRL's own format (one ``\\n`` per row), so a resumed curve has one
    line ending throughout, and its files equal those of a run that logged the same rows without a break."""
    resumed, straight = tmp_path / "resumed", tmp_path / "straight"
    logged_run(resumed)
    logger = RunLogger(resumed, "logs")
    logger.resume_from(128)
    logger.log_metrics({METRIC: 4.0, "loss/loss_critic": 2.0}, 192)
    reference = RunLogger(straight, "logs")
    for step, value in ((64, 1.0), (128, 2.5), (192, 4.0)):
        reference.log_metrics({METRIC: value, "loss/loss_critic": value / 2}, step)
    files = sorted(p.relative_to(straight) for p in straight.rglob("*.csv"))
    assert len(files) == 2
    for name in files:
        assert (resumed / name).read_bytes() == (straight / name).read_bytes(), name
    assert b"\r" not in (resumed / files[0]).read_bytes()


def test_a_kill_right_after_the_trimmed_copy_is_written_leaves_the_curves_intact(tmp_path):
    logged_run(tmp_path)
    csv_path = tmp_path / "logs" / "scalars" / f"{METRIC}.csv"
    before = {p: p.read_bytes() for p in (tmp_path / "logs" / "scalars").rglob("*.csv")}
    # The worst moment: the trimmed copy is on disk and the original not yet replaced. The child kills itself
    # with SIGKILL (no cleanup can run) in place of the first rename.
    child = textwrap.dedent(f"""
        import os, signal
        import flowrl.run_logger as run_logger
        run_logger.os.replace = lambda src, dst: os.kill(os.getpid(), signal.SIGKILL)
        run_logger.RunLogger({str(tmp_path)!r}, "logs").resume_from(128)
    """)
    out = subprocess.run([sys.executable, "-c", child], capture_output=True, text=True, timeout=120)
    assert out.returncode == -signal.SIGKILL, out.stderr[-2000:]
    assert {p: p.read_bytes() for p in before} == before  # every original CSV byte-identical
    assert len(list(tmp_path.rglob("*.csv.tmp"))) == 1  # the child did die mid-trim
    # The next resume trims normally and replaces the stale copy.
    RunLogger(tmp_path, "logs").resume_from(128)
    assert RunLogger(tmp_path, "logs").read_scalar(METRIC) == [(64, 1.0), (128, 2.5)]
    assert csv_path.read_text().splitlines() == ["64,1.0", "128,2.5"]
    assert not list(tmp_path.rglob("*.tmp"))
