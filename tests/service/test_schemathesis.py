"""schemathesis against the service's own OpenAPI schema, over a real loopback server.

Bounded: a fixed number of examples per operation, derandomised, no example database. Every
built-in check runs except ``positive_data_acceptance``: the batch contract has cross-field
rules JSON Schema cannot state (block lengths follow channel rates and the interval, channel
ids come from the layout catalogue, sequence numbers and times only move forward), so
schema-valid requests are legitimately refused with 404/409/422 (notes section 3, ST202).
"""

from __future__ import annotations

import hypothesis
import pytest
import schemathesis
from schemathesis.checks import CHECKS

from articulation.service import Settings, create_app
from articulation.service.schemas import ARROW_MEDIA_TYPE
from tests.service.conftest import make_settings, running_server

MAX_EXAMPLES = 10


@schemathesis.serializer(ARROW_MEDIA_TYPE)
def _arrow_bytes(ctx, value):
    """Send generated binary bodies as they are (the server must refuse garbage with a 4xx)."""
    if isinstance(value, bytes):
        return value
    return str(value).encode()


@pytest.fixture(scope="module")
def live_api(tmp_path_factory):
    with running_server(make_settings(tmp_path_factory.mktemp("st"))) as s:
        yield s


# The schema is what the app publishes; building it touches no disk (the store opens in the
# lifespan). The calls go to the live server of the ``live_api`` fixture.
schema = schemathesis.openapi.from_dict(create_app(Settings()).openapi())
EXCLUDED = [c for c in CHECKS.get_all() if c.__name__ == "positive_data_acceptance"]


@schema.parametrize()
@hypothesis.settings(max_examples=MAX_EXAMPLES, deadline=None, derandomize=True, database=None,
                     suppress_health_check=list(hypothesis.HealthCheck))
def test_api_conforms_to_its_schema(case, live_api):
    base, app, tok = live_api
    if case.meta is not None and case.meta.generation.mode.is_negative:
        # Negative cases go out as generated (a mutated or missing Authorization included).
        case.call_and_validate(base_url=base, excluded_checks=EXCLUDED)
        return
    vid = case.path_parameters.get("vehicle_id") if case.path_parameters else None
    if isinstance(vid, str) and len(vid) % 2 == 0:
        case.path_parameters["vehicle_id"] = "bus-1"  # half the cases reach a real vehicle
    role = "ingest" if case.path.endswith("/batches") and case.method == "POST" else "maintain"
    case.call_and_validate(base_url=base, headers=tok.h(role), excluded_checks=EXCLUDED)
