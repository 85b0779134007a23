"""What a bad spec is told: one :class:`~articulation.errors.ConfigError` line naming each
offending key path (``faults[2].severities[0]``, indices from 0) and what was expected, built from
pydantic's errors against the models of :mod:`articulation.campaigns.spec.document`."""

from __future__ import annotations

from typing import get_args, get_origin

from pydantic import BaseModel, ValidationError

from articulation.campaigns.spec.document import _RuleError
from articulation.errors import ConfigError


def _err(where: str, message: str) -> ConfigError:
    return ConfigError(f"campaign spec: {where}: {message}")


def _model_in(annotation) -> type[BaseModel] | None:
    """The model class a field's annotation holds (directly or as array items), if any."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for arg in get_args(annotation):
        found = _model_in(arg)
        if found is not None:
            return found
    return None


def _is_table_of_keys(annotation) -> bool:
    """Whether a field's annotation holds a dict (a TOML table of free keys, e.g.
    ``[conditions.profiles]``), directly or inside a union or ``Annotated``."""
    if get_origin(annotation) is dict:
        return True
    return any(_is_table_of_keys(arg) for arg in get_args(annotation))


def _key_path(root: type[BaseModel], loc: tuple):
    """A pydantic error location as a TOML key path (``faults[2].severities[0]``,
    ``conditions.profiles.city.weight``), with the model it ends in and the last field on the
    way. The member tags of a union ('int', 'str') are not keys and are left out; the key of a
    table of free keys is."""
    path, fld = "", None
    model: type[BaseModel] | None = root
    free_key = False
    for part in loc:
        if isinstance(part, int):
            path += f"[{part}]"
        elif free_key and part != "[key]":
            path, free_key = f"{path}.{part}", False
        elif model is not None and part in model.model_fields:
            fld = model.model_fields[part]
            path = f"{path}.{part}" if path else part
            model = _model_in(fld.annotation)
            free_key = _is_table_of_keys(fld.annotation)
    return path, model, fld


_TABLE_TYPES = {"model_type", "model_attributes_type", "dict_type"}
_ARRAY_TYPES = {"tuple_type", "list_type"}
_MAX_LISTED = 10


def _error_text(exc: ValidationError, root: type[BaseModel]) -> str:
    """All that pydantic found in one line: ``key.path: what was expected, was X`` each."""
    errors = exc.errors()
    locs = [tuple(e["loc"]) for e in errors]
    found: dict = {}
    for e in errors:
        loc, kind, raw = tuple(e["loc"]), e["type"], e["msg"]
        if kind == "too_short" and any(x[: len(loc)] == loc and x != loc for x in locs):
            continue  # the array's bad items do not count: the items' own errors say it all
        cause = e.get("ctx", {}).get("error")
        desc, key = None, None
        if isinstance(cause, _RuleError):
            path, text = _key_path(root, loc + cause.loc)[0], str(cause)
        elif kind == "extra_forbidden":
            parent, model, _ = _key_path(root, loc[:-1])
            path = f"{parent}.{loc[-1]}" if parent else str(loc[-1])
            text = f"unknown key; known: {', '.join(model.model_fields) if model else 'none'}"
        elif kind == "missing":
            path = _key_path(root, loc[:-1])[0] or "top level"
            text, key = f"needs {loc[-1]!r}", (path, loc[-1])
        else:
            path, _, fld = _key_path(root, loc)
            desc = fld.description if fld is not None else None
            if kind in ("literal_error", "enum"):
                what = fld.title if fld is not None and fld.title else "value"
                text = f"unknown {what} {e['input']!r}; expected {e['ctx']['expected']}"
                desc = None
            elif kind in _TABLE_TYPES:
                text, desc = f"must be a table, was {e['input']!r}", None
            elif kind in _ARRAY_TYPES:
                text = f"must be an array, was {e['input']!r}"
            else:
                text = f"{raw.removeprefix('Value error, ')}, was {e['input']!r}"
        # errors of one path are the members of a union (their tags are not in the path)
        entry = found.setdefault(
            key or path,
            {"path": path, "texts": [], "raws": [], "input": e.get("input"), "desc": desc},
        )
        entry["texts"].append(text)
        entry["raws"].append(raw)
    parts = []
    for entry in found.values():
        if len(entry["texts"]) == 1:
            text = entry["texts"][0]
        else:  # one message naming what each member accepts
            wants = dict.fromkeys(r.removeprefix("Input should be ") for r in entry["raws"])
            text = f"Input should be {' or '.join(wants)}, was {entry['input']!r}"
        desc = f" ({entry['desc']})" if entry["desc"] else ""
        parts.append(f"{entry['path']}: {text}{desc}")
    if len(parts) > _MAX_LISTED:
        parts[_MAX_LISTED:] = [f"and {len(parts) - _MAX_LISTED} more"]
    return "; ".join(parts)
