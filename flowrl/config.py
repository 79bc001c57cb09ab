"""Where flowrl's Hydra configs live: inside the package, so a wheel install finds them as an editable one does.

``flowrl/conf/`` holds ``flowrl-train``'s and ``flowrl-eval``'s configs and the groups they compose (``env/``,
``input/``, ``model/``, ...); ``flowrl/flow/conf/`` holds the TinyFlowNet tools' (``flowrl-flow-data``,
``flowrl-flow-train`` with its ``schedule/`` group, ``flowrl-flow-eval``), kept apart so that each command's
``--help`` lists only the groups it accepts. Users add groups of their own through Hydra's search path
(``hydra.searchpath=[file:///path/to/my_conf]``, see README "Your own configs").
"""

from __future__ import annotations

import sys
from pathlib import Path

from flowrl.errors import UserValueError, report_user_errors

PACKAGE_DIR = Path(__file__).resolve().parent
CONFIG_DIR = PACKAGE_DIR / "conf"
"""``flowrl-train`` / ``flowrl-eval`` configs and groups."""
FLOW_CONFIG_DIR = PACKAGE_DIR / "flow" / "conf"
"""``flowrl-flow-*`` configs and the ``schedule`` group."""


def require_config_dir(directory: Path = CONFIG_DIR) -> Path:
    """Returns ``directory``; raises a one-line error when the installed package lacks its configs."""
    if not (directory.is_dir() and any(directory.glob("*.yaml"))):
        raise FileNotFoundError(f"flowrl's Hydra configs are missing from {directory}: this install is incomplete; "
                                f"reinstall flowrl (`pip install --force-reinstall flowrl` or `pip install -e .`)")
    return directory


def group_options(directory: Path) -> dict[str, list[str]]:
    """flowrl's own config groups under ``directory`` (``env``, ``input``, ...; not Hydra's) and their options."""
    return {str(group.relative_to(directory)): sorted(option.stem for option in group.glob("*.yaml"))
            for group in sorted(directory.rglob("*")) if group.is_dir() and group.relative_to(directory).parts[0]
            != "hydra" and any(group.glob("*.yaml"))}


def check_group_choices(overrides: list[str], directory: Path = CONFIG_DIR) -> None:
    """Refuses a command-line choice that is not an option of its flowrl config group, in one line that lists them.

    Hydra would refuse it too, but over a dozen lines with its search path. Only what this check can be sure of is
    checked: single choices and comma sweeps of flowrl's own groups. Everything else (globs, deletions, Hydra's
    flags, a command line that extends the search path, where a user's own options may live) is left to Hydra.
    """
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.errors import OverrideParseException

    overrides = [arg for arg in overrides if arg not in ("-m", "--multirun")]  # the one flag that changes no choice
    if any(arg.startswith(("-", "hydra.searchpath", "+hydra.searchpath")) for arg in overrides):
        return
    try:
        parsed = OverridesParser.create().parse_overrides(overrides)
    except OverrideParseException:
        return  # Hydra reports its own grammar errors
    groups = group_options(directory)
    for override in parsed:
        options = groups.get(override.key_or_group)
        if options is None or override.is_delete():
            continue
        if override.value_type is not None and override.value_type.name in ("CHOICE_SWEEP", "SIMPLE_CHOICE_SWEEP"):
            choices = list(override.sweep_string_iterator())
        elif override.is_sweep_override():
            continue  # glob, range, interval: Hydra expands them
        else:
            value = override.value()
            choices = value if isinstance(value, list) else [value]  # a list selects several options at once
        for choice in choices:
            if isinstance(choice, str) and "${" in choice:
                continue  # an interpolation: Hydra resolves it
            if choice is not None and str(choice) not in options:
                raise UserValueError(f"{override.key_or_group}={choice} is not one of flowrl's "
                                     f"{override.key_or_group} options: {', '.join(options)}")


def refuse_unknown_choices(command: str, directory: Path = CONFIG_DIR) -> None:
    """Runs :func:`check_group_choices` on this process's command line before Hydra starts; a bad choice exits 2
    with ``<command>: error: ...``."""
    report_user_errors(command)(check_group_choices)(sys.argv[1:], directory)
