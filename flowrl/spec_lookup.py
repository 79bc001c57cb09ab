"""spec_of: an entry of an env's observation spec, or an error that names who needed it and what the env offers.

One look-up for everything that builds itself from an env's specs (the transforms, ``make_actor_critic``), so a
missing key reads the same wherever it is found missing.
"""

from __future__ import annotations

from tensordict.utils import NestedKey
from torchrl.data import Composite, TensorSpec


class MissingSpecKeyError(KeyError, ValueError):
    """An observation key the env does not emit. A ``KeyError`` (a missing key) and a ``ValueError`` (a wrong
    argument), so code that catches either keeps working; its message is printed as is, not quoted as a key."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else ""


def spec_of(spec: Composite, key: NestedKey, who: str) -> TensorSpec:
    """``spec[key]``, or a ``MissingSpecKeyError`` naming ``who`` (the reader), the key and the keys there are."""
    if key not in spec.keys(True, True):
        available = sorted(map(str, spec.keys(True, True)))
        raise MissingSpecKeyError(f"{who} reads {key!r}, which the env does not emit ({key!r} is not in the env's "
                                  f"observation spec {available}); pass the right key, or add the transform or "
                                  f"enable the env option that makes it")
    return spec[key]
