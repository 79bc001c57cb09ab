"""Where flowrl's Hydra configs live: inside the package, so a wheel install finds them as an editable one does.

``flowrl/conf/`` holds ``flowrl-train``'s and ``flowrl-eval``'s configs and the groups they compose (``env/``,
``input/``, ``model/``, ...); ``flowrl/flow/conf/`` holds the TinyFlowNet tools' (``flowrl-flow-data``,
``flowrl-flow-train`` with its ``schedule/`` group, ``flowrl-flow-eval``), kept apart so that each command's
``--help`` lists only the groups it accepts. Users add groups of their own through Hydra's search path
(``hydra.searchpath=[file:///path/to/my_conf]``, see README "Your own configs").
"""

from pathlib import Path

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
