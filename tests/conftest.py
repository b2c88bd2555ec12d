"""The whole suite: how it runs on two workers (pytest-xdist), and how a slow test shares
its setup.

`make test` (README, .ci/run) runs ``pytest -n 2 --dist loadgroup``: each test goes to
whichever of the two worker processes is free, except that every test of a module whose
tests share a module- or class-scoped fixture goes, with the rest of that module, to one
worker (the hook below gives them the module's ``xdist_group``), so the fixture is set up
once, as in a plain ``pytest`` run. A plain ``pytest`` (no ``-n``) runs everything in one
process, as before.

The workers take the work in the order of the collection, which the hook sorts longest
first (xdist's own order, by the number of tests in a group, is switched off): the two
Chromium groups (with ``SECOND_OPENER`` before the second, see there), then the modules
with a shared setup, then the single tests of the modules in ``SLOW_FIRST``, then the rest,
so that a long test never starts last while the other worker has nothing left to do.

A new slow test:

- an expensive setup that several tests read (a trained learner, a flown mission, a served
  studio, a Chromium browser) is a ``scope="module"`` fixture in the test's module; nothing
  more is needed, the hook keeps the module on one worker. A test that changes what the
  fixture holds (a learner it trains further, a studio it starts flying) must put it back
  or build its own, since other tests read it after;
- the browser is ``tests/server/conftest.py``'s ``chromium`` (module scope, one launch per
  module). Every module with a test that uses it runs, whole, in one of two groups: the
  modules whose pages draw viser's 3D view (software WebGL, the heavy part of a page) in
  ``chromium``, those in ``PANELS_ONLY`` (their pages route the 3D view away) in
  ``chromium-panels``; so at most one page draws the 3D view at a time, as in a plain run
  (those pages measure against the wall clock). A new browser module goes to ``chromium``
  unless its pages never load the 3D view. ``chromium`` is not a session fixture on
  purpose: while Playwright's sync API is open it marks its asyncio loop as running in the
  main thread, which would break any later test that runs a loop there;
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


#: browser modules whose pages never load viser's 3D view (they route it away): the
#: ``chromium-panels`` group, beside ``chromium``'s pages that draw it
PANELS_ONLY = frozenset(
    {
        "tests/server/test_dashboard_browser.py",
        "tests/server/test_missions_browser.py",
        "tests/server/test_recordings_api_browser.py",
        "tests/server/test_researcher_browser.py",
    }
)
#: modules whose first test compiles the same kernels on a cold numba cache (the learner's
#: selection, ~50 s of CPU): one group, so one worker compiles them and the next test loads
#: them, where the two workers took one each and compiled them twice at once
SHARED_COMPILE = {
    "tests/learner/test_kernel.py": "learner-selection",
    "tests/learner/test_lwrq.py": "learner-selection",
}
#: modules whose single (ungrouped) tests are among the suite's longest (``--durations``),
#: longest first: started before the other single tests
SLOW_FIRST = (
    "tests/server/test_training.py",
    "tests/server/test_serial.py",
    "tests/server/test_controller_tuning.py",
    "tests/server/test_hardening_stop.py",
    "tests/server/test_jobs_kill.py",
    "tests/server/test_sweep_ray.py",
    "tests/learner/test_airship_reproduce.py",
    "tests/learner/test_case_studies_ch4.py",
    "tests/sim/test_airship.py",
    "tests/sim/test_controller.py",
    "tests/sim/test_pilot.py",
)


def pytest_configure(config: pytest.Config) -> None:
    """The workers take the groups in the collection's order (see the module doc), not
    xdist's order by the number of tests in a group."""
    if hasattr(config.option, "loadscopereorder"):
        config.option.loadscopereorder = False


#: the module taken by the second worker first, while the first one's studio (``chromium``)
#: compiles the studio's kernels on a cold numba cache: it compiles none of them (its wheel's
#: copy has a cache of its own), so the ``chromium-panels`` studio it starts next loads
#: them, where two studios starting at once both compiled them
SECOND_OPENER = "tests/server/test_package.py"


def _rank(module: str, group: str | None) -> tuple[int, int]:
    if group == "chromium":
        return 0, 0
    if group == SECOND_OPENER:
        return 0, 1
    if group is not None and group.startswith("chromium"):
        return 0, 2
    if group is not None:
        return 1, 0
    if module in SLOW_FIRST:
        return 2, SLOW_FIRST.index(module)
    return 3, 0


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Keep the tests of a module with a shared (module- or class-scoped) fixture on one
    xdist worker: the group is the module's path. Every module with a test that drives
    Chromium goes, whole, to one of two groups, ``chromium`` or ``chromium-panels`` (see
    the module doc), the modules of ``SHARED_COMPILE`` to theirs. A test's own
    ``xdist_group`` wins. Then the longest work first:
    the order, stable within a module, in which the workers take it."""
    browser_modules = {
        item.nodeid.split("::", 1)[0] for item in items if "chromium" in item.fixturenames
    }
    for item in items:
        if item.get_closest_marker("xdist_group") is not None:
            continue
        module = item.nodeid.split("::", 1)[0]
        if module in browser_modules:
            name = "chromium-panels" if module in PANELS_ONLY else "chromium"
            item.add_marker(pytest.mark.xdist_group(name))
        elif module in SHARED_COMPILE:
            item.add_marker(pytest.mark.xdist_group(SHARED_COMPILE[module]))
        elif _shares_a_module_fixture(item):
            item.add_marker(pytest.mark.xdist_group(module))

    def key(item: pytest.Item) -> tuple[int, int]:
        mark = item.get_closest_marker("xdist_group")
        group = None if mark is None else str(mark.args[0] if mark.args else mark.kwargs["name"])
        return _rank(item.nodeid.split("::", 1)[0], group)

    items.sort(key=key)
