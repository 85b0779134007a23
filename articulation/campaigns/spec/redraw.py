"""A freshly drawn set of a spec (``campaign run SPEC --redraw SEED``): new vehicles, new
conditions, the same everything else.

When figures are reported, a set drawn afresh is run beside the spec as written, so that
nobody (not even the spec's author, who has seen its figures) can have tuned on it
(``docs/campaigns.md``, "The evaluation protocol"). :func:`redrawn` derives from ``SEED``:

* as many vehicle seeds as the spec has, drawn without replacement from
  :data:`~articulation.campaigns.spec.protocol.FRESH_SEEDS` and sorted;
* a new conditions seed (when the spec has ``[conditions]``), so every trip's profile, speed
  band, road class and load and every drawn onset are drawn again.

Both come from ``numpy.random.default_rng(SeedSequence(SEED))``, in that order. The new spec
is the old document with those seeds, the role ``held_out`` (a fresh vehicle is one nobody has
seen), the name ``<name>-fresh<SEED>`` and a ``[redraw]`` table recording the seed and what was
replaced; it is validated like any spec.
"""

from __future__ import annotations

import copy

import numpy as np

from articulation.campaigns.spec.campaign import CampaignSpec
from articulation.campaigns.spec.loading import spec_from_dict
from articulation.campaigns.spec.protocol import FRESH_SEEDS
from articulation.errors import ConfigError

__all__ = ["redrawn"]

_MAX_SEED = 2**63 - 1


def redrawn(spec: CampaignSpec, seed: int) -> CampaignSpec:
    """The freshly drawn set of ``spec`` for ``seed`` (see the module docstring).

    Parameters
    ----------
    spec : CampaignSpec
        A monitor spec (not itself a fresh draw).
    seed : int
        The redraw seed, >= 0.

    Returns
    -------
    CampaignSpec
    """
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError(f"--redraw needs a seed >= 0, was {seed!r}")
    if spec.kind != "monitor":
        raise ConfigError(f"campaign {spec.name!r} is a {spec.kind} campaign: it has no vehicles")
    if spec.redraw is not None:
        raise ConfigError(
            f"campaign {spec.name!r} is already a fresh draw (of {spec.redraw.spec!r}, "
            f"seed {spec.redraw.seed}); redraw the spec it was drawn from"
        )
    rng = np.random.default_rng(np.random.SeedSequence(seed))
    first, end = FRESH_SEEDS
    seeds = sorted(int(s) for s in rng.choice(end - first, size=len(spec.seeds), replace=False))
    doc = copy.deepcopy(spec.to_dict())
    camp = doc["campaign"]
    for key in ("seeds", "n_seeds", "first_seed"):
        camp.pop(key, None)
    camp["seeds"] = [first + s for s in seeds]
    camp["role"] = "held_out"
    suffix = f"-fresh{seed}"
    camp["name"] = spec.name[: 64 - len(suffix)] + suffix
    camp["description"] = (
        f"A fresh draw (seed {seed}) of {spec.name!r}: new vehicles and conditions. "
        + spec.description
    ).strip()
    old_conditions = None
    if "conditions" in doc:
        old_conditions = doc["conditions"]["seed"]
        doc["conditions"]["seed"] = int(rng.integers(0, _MAX_SEED))
    doc["redraw"] = {"seed": seed, "spec": spec.name, "seeds": list(spec.seeds)}
    if old_conditions is not None:
        doc["redraw"]["conditions_seed"] = old_conditions
    return spec_from_dict(doc)
