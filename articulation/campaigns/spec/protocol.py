"""The evaluation protocol's seed rule: which vehicle seeds a spec of each role may use.

Limits and thresholds may be tuned on some campaigns and must never have seen others (issue
11, item 1; ``docs/campaigns.md``, "The evaluation protocol"). A spec says which it is by
``campaign.role``, and its vehicle seeds must come from that role's range:

=================  =====================  ==================================================
role               vehicle seeds          what it is for
=================  =====================  ==================================================
``development``    any outside the two    smoke, detection, golden and test specs, a user's
                   ranges below           own: tuning on them is allowed
``tuning``         :data:`TUNING_SEEDS`   ``tuning.toml``: limits may be tuned on it
``held_out``       :data:`HELD_OUT_SEEDS` ``generalisation.toml``: never tuned on; a fresh
                   or :data:`FRESH_SEEDS` draw (``--redraw``) is held out too and takes its
                                          seeds from :data:`FRESH_SEEDS`
=================  =====================  ==================================================

So a held-out seed (or a freshly drawn one) cannot appear in a tuning or development spec:
the spec is refused when it is loaded, and ``tests/campaigns/test_protocol.py`` checks every
shipped spec. Ranges are half-open ``[first, end)``.
"""

from __future__ import annotations

from collections.abc import Iterable

__all__ = [
    "FRESH_SEEDS",
    "HELD_OUT_SEEDS",
    "ROLES",
    "TUNING_SEEDS",
    "seed_rule_violation",
]

#: Vehicle seeds of the specs that limits and thresholds may be tuned on, [first, end).
TUNING_SEEDS = (1000, 2000)
#: Vehicle seeds of the held-out specs, never tuned on, [first, end).
HELD_OUT_SEEDS = (2000, 3000)
#: Vehicle seeds of freshly drawn sets (``campaign run --redraw``), [first, end): far from every
#: hand-written seed, so a fresh vehicle is one nobody has seen.
FRESH_SEEDS = (1_000_000, 2**31)
#: The roles of a spec, ``campaign.role``.
ROLES = ("development", "tuning", "held_out")

_RESERVED = {"tuning": (TUNING_SEEDS,), "held_out": (HELD_OUT_SEEDS, FRESH_SEEDS)}


def _inside(seed: int, ranges) -> bool:
    return any(first <= seed < end for first, end in ranges)


def _written(ranges) -> str:
    return " or ".join(f"[{first}, {end})" for first, end in ranges)


def seed_rule_violation(role: str, seeds: Iterable[int], redrawn: bool = False) -> str | None:
    """What is wrong with a spec's vehicle seeds for its role, or None if nothing.

    Parameters
    ----------
    role : str
        One of :data:`ROLES`.
    seeds : iterable of int
        The spec's vehicle seeds.
    redrawn : bool
        The spec is a fresh draw (it has a ``[redraw]`` table): its seeds must all lie in
        :data:`FRESH_SEEDS`.

    Returns
    -------
    str or None
        A message naming the offending seeds and the allowed range.
    """
    seeds = list(seeds)
    if redrawn:
        bad = [s for s in seeds if not _inside(s, (FRESH_SEEDS,))]
        if bad:
            return f"a fresh draw takes its seeds from {_written((FRESH_SEEDS,))}; had {bad}"
        return None
    if role == "development":
        reserved = [r for rs in _RESERVED.values() for r in rs]
        bad = [s for s in seeds if _inside(s, reserved)]
        if bad:
            return (
                f"seeds {bad} are reserved for tuning or held-out specs "
                f"({_written(reserved)}); a development spec uses others"
            )
        return None
    allowed = _RESERVED[role][:1]  # a hand-written held-out spec uses the held-out range
    bad = [s for s in seeds if not _inside(s, allowed)]
    if bad:
        return f"a {role} spec takes its seeds from {_written(allowed)}; had {bad}"
    return None
