"""The order in which pytest-xdist hands the suite's tests to its workers (conftest.py's hooks call this module).

pytest-xdist's ``--dist loadgroup`` hands out *work units*, a test or an ``xdist_group`` of tests, in the order of the
collection (with ``--no-loadscope-reorder``, pyproject's ``addopts``). Two rules here keep both workers busy:

* **A module-scoped fixture is built once.** Such a fixture is built once per module *and per worker*, so the tests
  of a module that use one are put in one ``xdist_group`` (the module's, unless a test names its own group):
  the fixture (a trained run, a study with variants) is built on one worker only.
* **The longest units first** (longest-processing-time-first scheduling): the units are sorted by their tests'
  durations in ``tests/durations.json`` (seconds per test id: setup, call and teardown; a test missing there counts
  :data:`UNKNOWN_S`), so that no long unit starts last while the other worker idles.
* **The session's tiny study is built first, and waited for by no one.** The first test that needs it
  (:func:`tests.conftest.tiny_study_run`) leads; the setup of the others, which is the build or the wait for it
  wherever they ran when the file was recorded, is not counted, so that they are not handed out while it is built:
  the other worker runs other tests beside the study's two pool workers.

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


#: Seconds per test id: (setup, call, teardown).
Durations = dict[str, tuple[float, float, float]]


def recorded_durations(path: Path = DURATIONS_FILE) -> Durations:
    """The recorded seconds per test id, or none where the file is missing or not in this layout (the order is
    then the collection's)."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        return {str(k): (float(v[0]), float(v[1]), float(v[2])) for k, v in data.items()}
    except (OSError, ValueError, TypeError, KeyError, IndexError, AttributeError):
        return {}


def longest_units_first(items: list[pytest.Item], durations: Durations, shared: set[str]) -> None:
    """Sort ``items`` in place by work unit (a test, or all tests of one ``xdist_group``; its tests keep their
    order). ``shared``: the tests of a shared build, which the first of them makes (its unit leads) and the others
    wait for.

    The units are sorted by their summed duration, longest first (ties in the collection's order), the setup of the
    ``shared`` tests not counted; a ``shared`` unit is held back until the units handed out before it sum to the
    build's recorded time (the longest setup among ``shared``), the other worker's share while the build runs."""
    unit_of = {item.nodeid: _group(item) or item.nodeid for item in items}
    total: dict[str, float] = defaultdict(float)
    build_s = 0.0
    for item in items:
        setup, call, teardown = durations.get(item.nodeid, (0.0, UNKNOWN_S, 0.0))
        total[unit_of[item.nodeid]] += call + teardown + (0.0 if item.nodeid in shared else setup)
        if item.nodeid in shared:
            build_s = max(build_s, setup)
    units = list(dict.fromkeys(unit_of[item.nodeid] for item in items))  # in the collection's order
    waiting = {unit_of[nodeid] for nodeid in shared}
    builder = next((unit_of[item.nodeid] for item in items if item.nodeid in shared), None)
    order = [builder] if builder is not None else []
    held: list[str] = []
    handed_s = 0.0
    for unit in sorted((u for u in units if u != builder), key=lambda u: -total[u]):  # stable: ties as collected
        if unit in waiting and handed_s < build_s:
            held.append(unit)
            continue
        if held and handed_s >= build_s:
            order += held  # the longest first: the held units were sorted before this one
            held = []
        order.append(unit)
        handed_s += total[unit]
    order += held
    rank = {unit: i for i, unit in enumerate(order)}
    items.sort(key=lambda item: rank[unit_of[item.nodeid]])


PHASES = ("setup", "call", "teardown")


class DurationRecorder:
    """Records each test's phase durations as pytest reports them (in the controller, for every worker's tests) and
    writes them, sorted, to ``path`` at the end of the session: ``{test id: [setup, call, teardown]}``, seconds."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.seconds: dict[str, list[float]] = defaultdict(lambda: [0.0, 0.0, 0.0])

    def pytest_runtest_logreport(self, report: pytest.TestReport) -> None:
        self.seconds[report.nodeid][PHASES.index(report.when)] += report.duration

    def pytest_sessionfinish(self) -> None:
        rows = [f"{json.dumps(k)}: {json.dumps([round(t, 2) for t in v])}" for k, v in sorted(self.seconds.items())]
        text = "{\n" + ",\n".join(rows) + "\n}\n"
        tmp = self.path.with_name(self.path.name + ".tmp")
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, self.path)


def register_recorder(config: pytest.Config) -> None:
    """With ``--record-durations PATH``, record the durations in the controller (or in a run without xdist)."""
    path = config.getoption("--record-durations")
    if path and not hasattr(config, "workerinput"):
        config.pluginmanager.register(DurationRecorder(Path(path)), "guapo-duration-recorder")
