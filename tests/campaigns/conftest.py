"""Shared fixture: one uninterrupted local run of the shipped smoke campaign."""

import pytest

from articulation.campaigns.runner import run_campaign


@pytest.fixture(scope="session")
def smoke_reference(tmp_path_factory):
    """(directory, run_campaign result) of the smoke campaign on a 2-process local pool."""
    d = tmp_path_factory.mktemp("smoke_ref")
    return d, run_campaign("smoke", d, workers=2)
