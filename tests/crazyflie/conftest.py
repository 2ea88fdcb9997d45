"""Shared by the Crazyflie tests: one cflib TOC cache for the session (the SITL's TOCs
have fixed CRCs, so after the first connection cflib reads them from the cache)."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def toc_cache_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("cflib-toc")
