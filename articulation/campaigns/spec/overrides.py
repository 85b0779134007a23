"""The ``[monitor]`` table: dotted-key overrides of
:class:`~articulation.signal.monitor.MonitorConfig`, which owns those fields and their checks."""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable
from typing import TYPE_CHECKING, Any

from articulation.campaigns.spec.messages import _err
from articulation.errors import ParameterError

if TYPE_CHECKING:  # imported where used: the monitor is heavy
    from articulation.signal.monitor import MonitorConfig


def monitor_config(overrides: Iterable[tuple[str, Any]] = ()) -> MonitorConfig:
    """A :class:`~articulation.signal.monitor.MonitorConfig` with dotted-key overrides.

    Parameters
    ----------
    overrides : iterable of (str, value)
        ``"wear_on_delay_s"``, or a nested field such as ``"baseline.n_samples"`` or
        ``"displacement.min_snr"``; values in the field's unit.

    Returns
    -------
    MonitorConfig
    """
    from articulation.signal.monitor import MonitorConfig

    tree: dict = {}
    for key, value in overrides:
        node = tree
        *head, leaf = str(key).split(".")
        for part in head:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise _err(f"monitor.{key}", "sets a field inside a value")
        node[leaf] = value
    try:
        return _replace_tree(MonitorConfig(), tree)
    except (TypeError, AttributeError, ParameterError) as exc:
        raise _err("[monitor]", f"cannot apply {dict(overrides)!r}: {exc}") from None


def _replace_tree(obj, tree: dict):
    """``dataclasses.replace`` of every field in ``tree`` at once (so cross-field checks see
    the new values together), recursing into nested dataclass sections."""
    names = {f.name for f in dataclasses.fields(obj)}
    changes = {}
    for name, value in tree.items():
        if name not in names or name == "limits":
            raise AttributeError(f"no settable field {name!r} in {type(obj).__name__}")
        old = getattr(obj, name)
        if isinstance(value, dict):
            if not dataclasses.is_dataclass(old):
                raise AttributeError(f"{name!r} is not a section")
            changes[name] = _replace_tree(old, value)
            continue
        if dataclasses.is_dataclass(old):
            raise AttributeError(f"{name!r} is a section; set one of its fields")
        if isinstance(old, float) and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if old is not None and type(old) is not type(value):
            raise TypeError(f"{name!r} expects {type(old).__name__}, got {value!r}")
        changes[name] = value
    return dataclasses.replace(obj, **changes)
