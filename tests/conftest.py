"""Shared fixtures: configs loaded from the shipped YAML."""

from __future__ import annotations

import pytest

from crl2rt.config import Config, load_config


@pytest.fixture(scope="session")
def cfg() -> Config:
    return load_config(condition="load1-60hz")


@pytest.fixture(scope="session")
def cfg_load2() -> Config:
    return load_config(condition="load2-60hz")
