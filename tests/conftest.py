"""Test-suite plumbing shared by every folder: parallel runs and the validation's values.

**Parallel runs.** ``make test`` and ``make validate`` run pytest on one worker per CPU
(pytest-xdist, ``-n auto --dist loadgroup``; ``TEST_WORKERS=0`` runs the tests in the pytest
process itself). A module-scoped fixture is made once per worker that uses it, so the tests
that share an instance of one (the same fixture of the same module, with the same parameter)
are put in one group, and a group runs on one worker: each expensive fixture (the quick study,
a long bulk or channel run) is still made once. Tests that share nothing are spread one by one.
Session-scoped fixtures are cheap factories here and are made once per worker. The groups of
the tests marked ``heavy`` (a paper-scale run as their fixture) are queued first, so that they
start at once on different workers, and the light tests run on whichever worker is free
after them; xdist's own reordering (the groups by their number of tests) is switched off.

**Measured values.** The validation tests print each measured value on a line that starts with
a bracketed tag, their check's (``[T-06]``, ``[T-15 short]``) or their own (``[lammps]``). Under
xdist a worker's output does not reach the terminal, so the lines are taken from each test's
captured output and listed, test by test, in a "measured values" section at the end of the run
(with ``-s`` the lines go to the terminal directly and the section is empty).
"""

from __future__ import annotations

import re
from typing import Any

import pytest

#: Scopes whose fixtures are shared by several tests of one module.
SHARED_SCOPES = {"module", "package", "class"}
#: A value line: a bracketed tag, e.g. ``[T-06]``, ``[T-15 short]``, ``[lammps]``, then a space.
TAG = re.compile(r"^\[[^\]\s][^\]]*\] ")


def _shared_instances(item: pytest.Item) -> list[str]:
    """The module-scoped fixture instances ``item`` uses (its fixture closure), as keys."""
    info = getattr(item, "_fixtureinfo", None)
    if info is None:
        return []
    params = getattr(getattr(item, "callspec", None), "params", {})
    keys = []
    for name in item.fixturenames:
        defs = info.name2fixturedefs.get(name)
        if defs and defs[-1].scope in SHARED_SCOPES:
            where = item.nodeid.split("::")[0] if defs[-1].scope != "package" else ""
            param = f"={params[name]}" if name in params else ""
            # xdist reads the group after the last "@", unless a "]" follows it
            keys.append(re.sub(r"[\[\]@\s]", "_", f"{where}::{name}{param}"))
    return keys


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Marks the tests that share a module-scoped fixture instance with one ``xdist_group``
    (union of every test's instances, so chains of shared fixtures end in one group), and
    moves the groups of the tests marked ``heavy`` to the front."""
    parent: dict[str, str] = {}

    def root(k: str) -> str:
        while parent.setdefault(k, k) != k:
            parent[k] = parent[parent[k]]
            k = parent[k]
        return k

    uses = {item.nodeid: _shared_instances(item) for item in items}
    for keys in uses.values():
        for k in keys[1:]:
            parent[root(k)] = root(keys[0])
    group = {}
    for item in items:
        keys = uses[item.nodeid]
        group[item.nodeid] = root(keys[0]) if keys else item.nodeid
        if keys:
            item.add_marker(pytest.mark.xdist_group(group[item.nodeid]))
    # the groups of the heavy tests first, so that they start at once on different workers;
    # then the collection order
    heavy = {group[item.nodeid] for item in items if item.get_closest_marker("heavy")}
    items.sort(key=lambda item: group[item.nodeid] not in heavy)


def pytest_configure(config: pytest.Config) -> None:
    """Keeps xdist's work queue in the order of the collection (its default sorts the groups by
    their number of tests, which would queue the heavy groups behind the large light ones)."""
    if hasattr(config.option, "loadscopereorder"):
        config.option.loadscopereorder = False


_measured: list[tuple[str, list[str]]] = []


def pytest_runtest_logreport(report: pytest.TestReport) -> None:
    """Collects the tagged lines of a test's captured output (setup, call or teardown)."""
    # the report's own phase only (a later phase's report repeats the earlier sections)
    text = "".join(t for name, t in report.sections if name == f"Captured stdout {report.when}")
    lines = [ln.strip() for ln in text.splitlines() if TAG.match(ln.strip())]
    if lines:
        _measured.append((report.nodeid, lines))


def pytest_terminal_summary(terminalreporter: Any) -> None:
    """The measured values of the validation checks, test by test."""
    if not _measured:
        return
    terminalreporter.section("measured values")
    for nodeid, lines in sorted(_measured):
        terminalreporter.write_line(nodeid)
        for ln in lines:
            terminalreporter.write_line(f"    {ln}")
