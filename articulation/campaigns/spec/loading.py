"""A spec from a TOML document, a file or a shipped spec's name: validated, its monitor overrides
checked and every case expanded, so that a bad spec fails before anything runs."""

from __future__ import annotations

import os
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from articulation.campaigns.spec.campaign import CampaignSpec
from articulation.campaigns.spec.document import DRAWN, SpecDocument
from articulation.campaigns.spec.expansion import expand_cases
from articulation.campaigns.spec.messages import _error_text
from articulation.campaigns.spec.overrides import monitor_config
from articulation.errors import ConfigError, ParameterError

_SPEC_DIR = "specs"


def spec_from_dict(doc: dict) -> CampaignSpec:
    """Validate a TOML document (as a dict) into a :class:`CampaignSpec`, every case expanded;
    ConfigError names the offending keys."""
    try:
        d = SpecDocument.model_validate(doc)
    except ValidationError as exc:
        raise ConfigError(f"campaign spec: {_error_text(exc, SpecDocument)}") from None
    c = d.campaign
    common: dict[str, Any] = {
        "name": c.name,
        "kind": c.kind,
        "description": c.description,
        "role": c.role,
        "redraw": d.redraw,
        "scoring": d.scoring,
        "report": d.report.model_dump(exclude_unset=True),
        "source": doc,
    }
    if c.kind == "paper":
        return CampaignSpec(**common, paper=d.paper)
    spec = CampaignSpec(
        **common,
        seeds=c.seed_values(),
        # with [conditions] every trip draws its load and speeds: the cases say so
        loads=c.loads if d.conditions is None else (DRAWN,),
        speeds_kmh=c.speed_values(),
        duration_s=c.duration_s,
        drive=d.drive,
        conditions=d.conditions,
        commissioning=d.commissioning,
        nominal_replicates=d.nominal.replicates,
        nominal_duration_s=d.nominal.duration_s,
        faults=d.faults,
        combined=d.combined,
        explicit=d.cases,
        monitor=tuple(sorted(d.monitor.items())),
    )
    monitor_config(spec.monitor)  # the overrides, against MonitorConfig
    expand_cases(spec)  # every fault, against the fault grammar and the wear limits
    return spec


def spec_path(path_or_name: str | Path) -> Path:
    """The TOML file a spec argument names, one way only (see :func:`load_spec`).

    A ``Path``, or a string ending in ``.toml`` or holding a path separator, is a file path. A
    bare name is the shipped spec of that name if there is one, else a file of that name. A
    directory is never a spec, so a directory ``./smoke`` (an earlier ``--out smoke``) does not
    hide the shipped ``smoke``; a bare name that is both a shipped spec and a file here is
    refused as ambiguous (``./smoke`` names the file).
    """
    text = str(path_or_name)
    p = Path(text)
    seps = {sep for sep in ("/", os.sep, os.altsep) if sep is not None}
    if isinstance(path_or_name, Path) or text.endswith(".toml") or any(s in text for s in seps):
        if p.is_dir():
            raise ConfigError(f"campaign spec {text!r} is a directory, not a TOML file")
        if not p.is_file():
            raise ConfigError(f"campaign spec file {text!r} does not exist")
        return p
    shipped = Path(str(resources.files("articulation.campaigns") / _SPEC_DIR / f"{text}.toml"))
    if shipped.is_file():
        if p.is_file():
            raise ConfigError(
                f"campaign spec {text!r} is ambiguous: both a shipped spec and a "
                f"file here; write ./{text} for the file"
            )
        return shipped
    if p.is_file():
        return p
    known = sorted(q.stem for q in shipped.parent.glob("*.toml"))
    here = " (a directory of that name is not a spec)" if p.is_dir() else ""
    raise ConfigError(
        f"no campaign spec {text!r}: no such file and no shipped spec of that "
        f"name{here}; shipped: {known}"
    )


def load_spec(path_or_name: str | Path) -> CampaignSpec:
    """Read a spec from a TOML file, or a shipped one by name (``table2``, ``detection``,
    ``smoke``); :func:`spec_path` says which."""
    p = spec_path(path_or_name)
    try:
        doc = tomllib.loads(p.read_text())
    except OSError as exc:
        raise ConfigError(f"cannot read campaign spec {str(path_or_name)!r}: {exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"campaign spec {str(p)!r} is not valid TOML: {exc}") from None
    try:
        return spec_from_dict(doc)
    except ParameterError as exc:
        raise ConfigError(f"campaign spec {str(p)!r}: {exc}") from None


def shipped_spec_path(name: str) -> Path:
    """Path of a spec shipped in ``articulation/campaigns/specs``."""
    p = Path(str(resources.files("articulation.campaigns") / _SPEC_DIR / f"{name}.toml"))
    if not p.exists():
        known = sorted(q.stem for q in p.parent.glob("*.toml"))
        raise ConfigError(f"no shipped campaign spec {name!r}; shipped: {known}")
    return p
