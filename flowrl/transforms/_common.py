"""Small checks shared by flowrl's transforms: key arguments, image layout, reset keys, chain order.

Spec look-ups (``spec_of``) are ``flowrl.spec_lookup``'s, shared with the agent builder; the transforms import it
from here with the other helpers.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict.utils import NestedKey
from torchrl.data import TensorSpec
from torchrl.envs import Compose, Transform

from flowrl import keys
from flowrl.spec_lookup import spec_of  # noqa: F401  (the transforms import it from here with the helpers below)


def key_list(keys_: Sequence[NestedKey] | NestedKey) -> list[NestedKey]:
    """A key or a list of keys as a list, as TorchRL's ``in_keys``/``out_keys`` take them (a tuple is one nested key)."""
    return [keys_] if isinstance(keys_, (str, tuple)) else list(keys_)


def suffixed(keys_: Sequence[NestedKey], suffix: str) -> list[NestedKey]:
    """Each key with ``suffix`` on its last name: ``pixels`` -> ``pixels_diff``, ``("cam", "rgb")`` -> ``("cam", "rgb_diff")``."""
    return [f"{k}{suffix}" if isinstance(k, str) else (*k[:-1], f"{k[-1]}{suffix}") for k in keys_]


def reject_singular_keys(who: str, kwargs: dict, example: str = "in_keys=['pixels']",
                         renamed: dict[str, str] | None = None) -> None:
    """One-line error for the old ``in_key=``/``out_key=``/``prev_key=`` arguments (TorchRL's are plural), and for
    the other old names in ``renamed`` (old name -> new one)."""
    old = [k for k in ("in_key", "out_key", "prev_key") if k in kwargs]
    if old:
        raise TypeError(f"{who} takes {', '.join(f'{k}s=[...]' for k in old)} (lists, as TorchRL transforms do), not "
                        f"{', '.join(f'{k}=' for k in old)}; e.g. {who}({example})")
    moved = [k for k in (renamed or {}) if k in kwargs]
    if moved:
        raise TypeError(f"{who} takes {', '.join(f'{renamed[k]}=[...]' for k in moved)}, not "
                        f"{', '.join(f'{k}=' for k in moved)}; e.g. {who}({example})")
    if kwargs:
        raise TypeError(f"{who} got unexpected arguments {sorted(kwargs)}")


def one_out_key_per_in_key(who: str, in_keys: list[NestedKey], out_keys: Sequence[NestedKey] | NestedKey,
                           name: str = "out_key") -> list[NestedKey]:
    """``out_keys`` as a list of one key per in_key, or a one-line ValueError naming both lists."""
    out_keys = key_list(out_keys)
    if not in_keys or len(out_keys) != len(in_keys):
        raise ValueError(f"{who} needs one {name} per in_key, got in_keys={in_keys} and {name}s={out_keys}")
    return out_keys


def shared_or_one_per_in_key(who: str, in_keys: list[NestedKey], others: Sequence[NestedKey] | NestedKey,
                             name: str) -> list[NestedKey]:
    """``others`` with one key per in_key: a single key is shared by every in_key; else a one-line ValueError."""
    others = key_list(others)
    if len(others) == 1:
        return others * len(in_keys)
    return one_out_key_per_in_key(who, in_keys, others, name)


def single_key(who: str, keys_: Sequence[NestedKey] | NestedKey, name: str, why: str) -> NestedKey:
    """The one key of ``keys_`` (a key or a one-element list), or a one-line ValueError saying why only one."""
    keys_ = key_list(keys_)
    if len(keys_) != 1:
        raise ValueError(f"{who} takes exactly one of {name}, got {name}={keys_}: {why}")
    return keys_[0]


def check_image_spec(spec: TensorSpec, key: NestedKey, who: str) -> None:
    """Images must be channels-first ``[*B, C, H, W]`` (uint8 or float), as flowrl envs and ToTensorImage give."""
    shape = spec.shape
    if len(shape) < 3:
        raise ValueError(f"{who} needs a channels-first image [*B, C, H, W] at {key!r}, got shape {tuple(shape)}")
    if shape[-1] <= 4 < shape[-3]:
        raise ValueError(f"{who}: {key!r} of shape {tuple(shape)} looks channels-last (H, W, C); put TorchRL's "
                         f"ToTensorImage (or PermuteTransform) before it")
    if not (spec.dtype.is_floating_point or spec.dtype == torch.uint8):
        raise ValueError(f"{who} needs uint8 (0-255) or floating (0-1) images at {key!r}, got dtype {spec.dtype}")


def reset_key_of(transform: Transform, explicit: NestedKey | None) -> NestedKey:
    """The partial-reset key: the explicit one, the parent env's only one, or ``"_reset"`` when standalone.

    Cached per parent (by id, so the transform stays picklable): ``parent.reset_keys`` rebuilds the env's done
    specs, which is slow, and every reset asks.
    """
    if explicit is not None:
        return explicit
    parent = transform.parent
    if parent is None:
        return keys.RESET
    cached = transform.__dict__.get("_flowrl_reset_key")
    if cached is not None and cached[0] == id(parent):
        return cached[1]
    reset_keys = parent.reset_keys
    if len(reset_keys) != 1:
        raise RuntimeError(f"{type(transform).__name__} cannot tell which of the reset keys {reset_keys} to use; "
                           f"pass reset_key= to its constructor")
    transform.__dict__["_flowrl_reset_key"] = (id(parent), reset_keys[0])
    return reset_keys[0]


def base_env_attribute(transform: Transform, name: str):
    """``transform.parent.base_env.<name>`` if the transform sits in an env and that attribute is an int, else None."""
    parent = transform.parent
    if parent is None:
        return None
    # Only a plain instance attribute: batched envs forward unknown attributes to their workers.
    value = getattr(parent.base_env, "__dict__", {}).get(name)
    return value if isinstance(value, int) and not isinstance(value, bool) else None


def transforms_after(transform: Transform) -> list[Transform]:
    """The transforms that follow ``transform`` in the Compose holding it (empty if it is not in a Compose)."""
    container = transform.__dict__.get("_container")
    container = container() if container is not None else None
    if not isinstance(container, Compose):
        return []
    chain = list(container.transforms)
    for i, t in enumerate(chain):
        if t is transform:
            return chain[i + 1:]
    return []
