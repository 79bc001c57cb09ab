"""An in-process command run (the `command` fixture) must leave the logging of the libraries it shares a process
with usable: Hydra's logging set-up closes every handler, and absl's (dm_control's) closes its stream."""

from absl import logging as absl_logging

from flowrl import evaluate


def test_an_in_process_command_leaves_absl_logging_usable(command, tmp_path):
    code, err = command(evaluate.main, f"run_dir={tmp_path}")
    assert code == 2 and err.startswith("flowrl-eval: error:")   # it ran through Hydra's logging set-up
    stream = absl_logging.get_absl_handler().python_handler.stream
    assert not stream.closed
    absl_logging.warning("absl can still log after an in-process command")
