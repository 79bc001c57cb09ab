"""User errors: what a user's input got wrong, reported by every command as one line instead of a traceback.

Every error a user can cause and fix (a bad config value, a run directory that already holds another run, an
unreadable file) derives from :class:`FlowrlUserError`. The command-line entry points wrap their work in
:func:`report_user_errors`, which prints such an error's message as one line on stderr and exits with status 2;
any other exception is a bug and keeps its full traceback. ``HYDRA_FULL_ERROR=1`` shows the traceback of user
errors too. The subclasses also derive from the built-in exception they refine (``ValueError``,
``FileNotFoundError``, ``FileExistsError``), so code that catches those keeps working.
"""

from __future__ import annotations

import argparse
import functools
import os
import sys

USAGE_EXIT_CODE = 2
"""Exit status of a command refused for its input (the shell convention for usage errors, as argparse)."""


class FlowrlUserError(Exception):
    """Base of the errors a user's input causes; the message says what was wrong and what to do."""


class UserValueError(FlowrlUserError, ValueError):
    """A config value, argument or file content that flowrl cannot use."""


class UserFileNotFoundError(FlowrlUserError, FileNotFoundError):
    """A file or directory the command needs does not exist."""


class RunExistsError(FlowrlUserError, FileExistsError):
    """The output location already holds a run or a file that the command would overwrite."""


def one_line(error: BaseException) -> str:
    """The first line of ``error``'s message (torch's and h5py's span several), or its type name if empty."""
    lines = str(error).strip().splitlines()
    return lines[0] if lines else type(error).__name__


def torch_load_reason(error: BaseException) -> str:
    """Why ``torch.load(..., weights_only=True)`` failed, in one line.

    For a file that is not a checkpoint torch's first line advises ``weights_only=False`` (running arbitrary
    code from the file), which is wrong advice for a damaged file; the unpickler's own reason follows later.
    """
    text = str(error)
    if "Weights only load failed" in text and "WeightsUnpickler error:" in text:
        detail = text.split("WeightsUnpickler error:", 1)[1].strip().splitlines()
        return f"not a torch checkpoint ({detail[0] if detail else 'unpickling failed'})"
    return one_line(error)


def find_user_error(error: BaseException) -> FlowrlUserError | None:
    """``error`` or the first of its causes that is a user error (Hydra's ``instantiate`` wraps what it calls)."""
    seen = set()
    while error is not None and id(error) not in seen:
        if isinstance(error, FlowrlUserError):
            return error
        seen.add(id(error))
        error = error.__cause__ or error.__context__
    return None


def report_user_errors(command: str):
    """Decorator for an entry point: a user error becomes ``<command>: error: <message>`` and exit status 2."""

    def decorate(function):
        @functools.wraps(function)
        def run(*args, **kwargs):
            try:
                return function(*args, **kwargs)
            except Exception as error:
                user_error = find_user_error(error)
                if user_error is None or os.environ.get("HYDRA_FULL_ERROR") == "1":
                    raise
                print(f"{command}: error: {one_line(user_error)}", file=sys.stderr, flush=True)
                sys.exit(USAGE_EXIT_CODE)

        return run

    return decorate


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1, else a one-line usage error (``--steps -5`` would otherwise do nothing and
    exit 0)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text}")
    return value
