"""Keeps an interruption (Ctrl-C, or ``sys.exit`` from a signal handler) what it is while it unwinds through
TorchRL's losses.

A TorchRL loss runs its networks inside ``params.to_module(network)``, a tensordict context. When the exception
passing out of that context is not an ``Exception`` (``SystemExit``, ``KeyboardInterrupt``), tensordict's
``__exit__`` puts the parameters back and returns a tensordict, whose truth value Python then asks for and
tensordict refuses: the interruption leaves as ``RuntimeError: Converting a tensordict to boolean value is not
permitted``. That matters on SLURM: submitit's timeout handler requeues the job and exits with ``sys.exit(-1)``
wherever the run is; as a RuntimeError it is an ordinary failure to Hydra, which reports the job failed, and the
sweep fails although the requeued job resumes from its checkpoint.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

INTERRUPTIONS = (SystemExit, KeyboardInterrupt)


def interruption_behind(error: BaseException) -> BaseException | None:
    """The interruption that ``error`` was raised while handling (its ``__context__`` chain), or None."""
    seen = set()
    cause = error.__context__
    while cause is not None and id(cause) not in seen:
        if isinstance(cause, INTERRUPTIONS):
            return cause
        seen.add(id(cause))
        cause = cause.__context__
    return None


@contextlib.contextmanager
def interruptions_kept() -> Iterator[None]:
    """Re-raises the interruption behind an error raised while it unwound, in place of that error.

    The error is one of cleaning up after the interruption (the tensordict one above), not a new failure: the
    interruption, with its exit code, is what the caller asked for and must see.
    """
    try:
        yield
    except Exception as error:
        interruption = interruption_behind(error)
        if interruption is None:
            raise
        raise interruption from None
