"""Shared test fixtures: compose flowrl's real Hydra configs, shrunk for a 2-core CPU."""

import logging
import sys

import pytest
import torch
from absl import logging as absl_logging
from hydra import compose, initialize_config_dir

from flowrl.config import CONFIG_DIR

# absl (dm_control's logging) makes its handler on whatever sys.stderr is when it is first imported: in a test
# session, pytest's capture file. An in-process Hydra run (the `command` fixture) reconfigures logging, which
# closes every handler, and absl's handler closes its stream unless it is sys.stderr at that moment; inside a
# test that captures output it is not, so pytest's capture file was closed and the session died at its end ("I/O
# operation on closed file") when a dm_control test ran before a `command` test. The process's own stderr is
# never closed by absl.
absl_logging.get_absl_handler().python_handler.setStream(sys.__stderr__)

pytest_plugins = ["_arm2d_fixtures"]  # `make` and `arm2d` of tests/envs and tests/render (tests/_arm2d_fixtures.py)


@pytest.fixture
def compose_train():
    """Returns ``f(*overrides)``: the ``train`` config with ``overrides``, as ``flowrl-train`` composes it."""

    def compose_with(*overrides: str):
        with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
            return compose("train", overrides=list(overrides))

    return compose_with


@pytest.fixture(autouse=True)
def _one_torch_thread():
    """Tests run single-threaded: faster on a shared 2-core machine, and deterministic."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@pytest.fixture
def command(monkeypatch, capsys):
    """Returns ``f(main, *args)``: runs an entry point in this process; returns its exit status and stderr.

    Hydra configures logging for its job; the root logger is restored afterwards so later tests see pytest's.
    """
    from hydra.core.global_hydra import GlobalHydra

    def run(main, *args):
        monkeypatch.setattr(sys, "argv", ["flowrl", *args])
        capsys.readouterr()
        root = logging.getLogger()
        handlers, level = root.handlers[:], root.level
        try:
            main()
            code = 0
        except SystemExit as exit_info:
            code = exit_info.code
        finally:
            GlobalHydra.instance().clear()
            root.handlers[:], root.level = handlers, level
        return code, capsys.readouterr().err

    return run
