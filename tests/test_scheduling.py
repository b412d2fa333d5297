"""The order in which the suite's tests are handed to the pytest-xdist workers (tests/scheduling.py)."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest

from tests import scheduling


@dataclass
class Item:
    """What the ordering reads of a collected test: its id and its ``xdist_group`` mark."""

    nodeid: str
    group: str | None = None
    marks: list[Any] = field(default_factory=list)

    def get_closest_marker(self, name: str) -> Any:
        return pytest.mark.xdist_group(self.group).mark if name == "xdist_group" and self.group else None


def _order(items: list[Item], durations: scheduling.Durations, shared: set[str]) -> list[str]:
    scheduling.longest_units_first(items, durations, shared)  # type: ignore[arg-type]
    return [i.nodeid for i in items]


def test_units_go_longest_first_with_a_groups_tests_together_and_ties_as_collected() -> None:
    items = [Item("a"), Item("g1", "g"), Item("b"), Item("g2", "g"), Item("c"), Item("new")]
    durations = {"a": (0.0, 1.0, 0.0), "b": (0.5, 4.0, 0.5), "c": (0.0, 1.0, 0.0), "g1": (2.0, 1.0, 0.0),
                 "g2": (0.0, 1.5, 0.0)}
    # b 5.0, the group 4.5, a, c and the unrecorded test 1.0 each (ties: a, c, new as collected)
    assert _order(items, durations, set()) == ["b", "g1", "g2", "a", "c", "new"]


def test_the_shared_build_leads_and_its_other_tests_wait_until_the_others_cover_it() -> None:
    items = [Item("x"), Item("study1"), Item("long"), Item("study2"), Item("mid"), Item("short")]
    durations = {"study1": (30.0, 2.0, 0.0), "study2": (30.0, 50.0, 0.0), "long": (0.0, 20.0, 0.0),
                 "mid": (0.0, 12.0, 0.0), "short": (0.0, 3.0, 0.0), "x": (0.0, 1.0, 0.0)}
    # study2 is the longest once its wait is left out, but is held until long + mid (32 s) cover the 30 s build
    assert _order(items, durations, {"study1", "study2"}) == ["study1", "long", "mid", "study2", "short", "x"]


def test_recorded_durations_round_trip_and_a_bad_file_gives_no_order(tmp_path: Path) -> None:
    path = tmp_path / "durations.json"
    recorder = scheduling.DurationRecorder(path)
    for when, seconds in (("setup", 0.25), ("call", 1.5), ("teardown", 0.125)):
        recorder.pytest_runtest_logreport(pytest.TestReport("t::a", ("t", 1, "a"), {}, "passed", None, when, [],
                                                            duration=seconds))
    recorder.pytest_sessionfinish()
    assert json.loads(path.read_text()) == {"t::a": [0.25, 1.5, 0.12]}
    assert scheduling.recorded_durations(path) == {"t::a": (0.25, 1.5, 0.12)}
    assert not list(tmp_path.glob("*.tmp"))
    for bad in ("{", '{"t::a": 3}', '["t::a"]'):
        path.write_text(bad)
        assert scheduling.recorded_durations(path) == {}
    assert scheduling.recorded_durations(tmp_path / "missing.json") == {}


def test_the_committed_durations_name_only_collected_tests(request: pytest.FixtureRequest) -> None:
    """tests/durations.json is readable; an id there that no longer exists is a stale figure (re-record it with
    ``make test-durations``)."""
    recorded = scheduling.recorded_durations()
    assert recorded, "tests/durations.json is missing or unreadable"
    collected = {item.nodeid for item in request.session.items}
    if len(collected) < 100:
        pytest.skip("only part of the suite was collected")
    stale = sorted(set(recorded) - collected)
    assert len(stale) <= len(recorded) // 10, f"{len(stale)} stale ids in tests/durations.json, e.g. {stale[:3]}"
