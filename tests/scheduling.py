"""The order in which pytest-xdist hands the suite's tests to its workers (conftest.py's hooks call this module).

pytest-xdist's ``--dist loadgroup`` hands out *work units*, a test or an ``xdist_group`` of tests, in the order of the
collection (with ``--no-loadscope-reorder``, pyproject's ``addopts``). Two rules here keep both workers busy:

* **A module-scoped fixture is built once.** Such a fixture is built once per module *and per worker*, so the tests
  of a module that use one are put in one ``xdist_group`` (the module's, unless a test names its own group):
  the fixture (a trained run, a study with variants) is built on one worker only.
* **The longest units first** (longest-processing-time-first scheduling): the units are sorted by their tests'
  durations in ``tests/durations.json`` (seconds per test id, setup and teardown included; a test missing there
  counts :data:`UNKNOWN_S`), so that no long unit starts last while the other worker idles. The tests of the
  session's tiny study (:func:`tests.conftest.tiny_study_run`) come first whatever their figures: the study's two
  pool workers fill both cores while it is built.

The file only orders the tests: a stale or missing entry changes no result. ``pytest --record-durations
tests/durations.json`` (``make test-durations``) measures it again.
"""

from __future__ import annotations

import json
import os
from collections import defaultdict
from pathlib import Path

import pytest

#: The committed durations, seconds per test id.
DURATIONS_FILE = Path(__file__).with_name("durations.json")
#: The duration a test without a recorded figure is given, seconds.
UNKNOWN_S = 1.0


def add_record_option(parser: pytest.Parser) -> None:
    parser.addoption("--record-durations", metavar="PATH", default=None,
                     help="write each test's duration (setup, call and teardown, seconds) as JSON to PATH")


def _group(item: pytest.Item) -> str | None:
    marker = item.get_closest_marker("xdist_group")
    if marker is None:
        return None
    return str(marker.args[0] if marker.args else marker.kwargs.get("name", "default"))


def group_module_fixture_tests(items: list[pytest.Item]) -> None:
    """Put each test that uses a module-scoped fixture, and names no group, in its module's ``xdist_group``."""
    for item in items:
        fixture_info = getattr(item, "_fixtureinfo", None)
        if fixture_info is None or _group(item) is not None:
            continue
        scopes = {d.scope for defs in fixture_info.name2fixturedefs.values() for d in defs}
        if "module" in scopes:
            item.add_marker(pytest.mark.xdist_group(f"module-fixtures:{item.module.__name__}"))


def recorded_durations(path: Path = DURATIONS_FILE) -> dict[str, float]:
    """The recorded seconds per test id, or none where the file is missing or unreadable (the order is then the
    collection's)."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    return {str(k): float(v) for k, v in data.items()} if isinstance(data, dict) else {}


def longest_units_first(items: list[pytest.Item], durations: dict[str, float], first: set[str]) -> None:
    """Sort ``items`` in place: the work units (a test, or all tests of one ``xdist_group``) by their summed
    duration, longest first, those holding a test id in ``first`` before all others; the tests of a unit keep
    their order, and ties keep the collection's."""
    unit_of = {item.nodeid: _group(item) or item.nodeid for item in items}
    total: dict[str, float] = defaultdict(float)
    leading: set[str] = set()
    for item in items:
        total[unit_of[item.nodeid]] += durations.get(item.nodeid, UNKNOWN_S)
        if item.nodeid in first:
            leading.add(unit_of[item.nodeid])
    position = {unit: i for i, unit in reversed(list(enumerate(unit_of[item.nodeid] for item in items)))}
    items.sort(key=lambda item: (unit_of[item.nodeid] not in leading, -total[unit_of[item.nodeid]],
                                 position[unit_of[item.nodeid]]))


class DurationRecorder:
    """Sums each test's phase durations as pytest reports them (in the controller, for every worker's tests) and
    writes them, sorted, to ``path`` at the end of the session."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.seconds: dict[str, float] = defaultdict(float)

    def pytest_runtest_logreport(self, report: pytest.TestReport) -> None:
        self.seconds[report.nodeid] += report.duration

    def pytest_sessionfinish(self) -> None:
        text = json.dumps({k: round(v, 2) for k, v in sorted(self.seconds.items())}, indent=0) + "\n"
        tmp = self.path.with_name(self.path.name + ".tmp")
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, self.path)


def register_recorder(config: pytest.Config) -> None:
    """With ``--record-durations PATH``, record the durations in the controller (or in a run without xdist)."""
    path = config.getoption("--record-durations")
    if path and not hasattr(config, "workerinput"):
        config.pluginmanager.register(DurationRecorder(Path(path)), "guapo-duration-recorder")
