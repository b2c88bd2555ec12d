"""The whole suite: how it runs on two workers (pytest-xdist), and how a slow test shares
its setup.

`make test` (README, .ci/run) runs ``pytest -n 2 --dist loadgroup``: each test goes to
whichever of the two worker processes is free, except that every test of a module whose
tests share a module- or class-scoped fixture goes, with the rest of that module, to one
worker (the hook below gives them the module's ``xdist_group``), so the fixture is set up
once, as in a plain ``pytest`` run. A plain ``pytest`` (no ``-n``) runs everything in one
process, as before.

A new slow test:

- an expensive setup that several tests read (a trained learner, a flown mission, a served
  studio, a Chromium browser) is a ``scope="module"`` fixture in the test's module; nothing
  more is needed, the hook keeps the module on one worker. A test that changes what the
  fixture holds (a learner it trains further, a studio it starts flying) must put it back
  or build its own, since other tests read it after;
- the browser is ``tests/server/conftest.py``'s ``chromium`` (module scope, one launch per
  module; every test that uses it runs on one worker, the ``chromium`` group); open pages
  with ``chromium.new_page()`` and close them. It is not a session fixture on purpose:
  while Playwright's sync API is open it marks its asyncio loop as running in the main
  thread, which would break any later test that runs a loop there;
- a studio is ``start_studio(tmp_path_factory.mktemp(...))`` in a module fixture: free
  ports and its own recordings folder, so two workers never share a port or a folder;
- files only under ``tmp_path`` / ``tmp_path_factory`` (each worker has its own), never in
  the checkout (``recordings/`` is read only);
- numba's compiled kernels are cached beside the sources (``cache=True``): the first
  worker to need one compiles it, the others load it.
"""

from __future__ import annotations

import pytest


def _shares_a_module_fixture(item: pytest.Item) -> bool:
    info = getattr(item, "_fixtureinfo", None)
    if info is None:
        return False
    for defs in info.name2fixturedefs.values():
        if defs and defs[-1].scope in ("module", "class", "package"):
            return True
    return False


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Keep the tests of a module with a shared (module- or class-scoped) fixture on one
    xdist worker: the group is the module's path. Every test that drives Chromium goes to
    one group, ``chromium``: one browser and its studio at a time on two cores, as in a
    plain run (their pages measure against the wall clock). A test's own ``xdist_group``
    wins."""
    for item in items:
        if item.get_closest_marker("xdist_group") is not None:
            continue
        if "chromium" in item.fixturenames:
            item.add_marker(pytest.mark.xdist_group("chromium"))
        elif _shares_a_module_fixture(item):
            item.add_marker(pytest.mark.xdist_group(item.nodeid.split("::", 1)[0]))
