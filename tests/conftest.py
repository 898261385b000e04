"""Shared test configuration.

Hypothesis profiles (chosen by the environment variable ``GEOM_HYPOTHESIS_PROFILE``,
as scipy does; CI sets ``ci``):

- ``dev`` (default): random examples, no deadline (first calls compile numba kernels).
- ``ci``: derandomized, so a CI run is repeatable, with fewer examples.
- ``thorough``: many examples, for hunting bugs locally.
"""

import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, settings

_COMMON = dict(deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("dev", max_examples=60, **_COMMON)
settings.register_profile("ci", max_examples=40, derandomize=True, print_blob=True, **_COMMON)
settings.register_profile("thorough", max_examples=1000, **_COMMON)
settings.load_profile(
    os.environ.get("GEOM_HYPOTHESIS_PROFILE", "ci" if os.environ.get("CI") else "dev")
)

FIXTURES = Path(__file__).resolve().parent.parent / "fixtures"


@pytest.fixture
def fixtures_dir():
    """The repository's ``fixtures/`` folder (small meshes, images, predicate cases)."""
    return FIXTURES


@pytest.fixture
def rng():
    """A deterministic random generator."""
    return np.random.default_rng(20261214)
