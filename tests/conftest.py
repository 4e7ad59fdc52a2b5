"""Shared test set-up: no test writes into the working directory's design cache (``results/designs``)."""

import pytest


@pytest.fixture(scope="session", autouse=True)
def _design_cache(tmp_path_factory):
    """Point ``COOPSIM_DESIGN_CACHE`` at a temporary folder for the whole session (session-scoped, so that
    module-scoped fixtures running ``coopsim paper`` or ``simulate`` see it too)."""
    mp = pytest.MonkeyPatch()
    cache = tmp_path_factory.mktemp("design_cache")
    mp.setenv("COOPSIM_DESIGN_CACHE", str(cache))
    yield cache
    mp.undo()
