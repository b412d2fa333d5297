"""The rliable statistics (experiments/robust_statistics.py, robust_table.py): pooled binomial intervals, the IQM, the
probability of improvement and their stratified bootstrap intervals, checked against rliable's own figures; and the
section they add to a study's table.json and table.md."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from guapo_robosuite.errors import ConfigError
from guapo_robosuite.experiments.reporting import table_rows, write_table
from guapo_robosuite.experiments.robust_statistics import (
    DEFAULT_REPS,
    improvement_interval,
    iqm,
    iqm_interval,
    pooled_success,
    probability_of_improvement,
    wilson,
)
from guapo_robosuite.experiments.robust_table import ROBUST_KEY, robust_section, seed_counts
from guapo_robosuite.experiments.statistics import clopper_pearson
from guapo_robosuite.methods import ALL_METHODS

# Per-seed success rates fed to rliable 1.2.0 (arch 7.2.0, scipy 1.17.1, numpy 2.4.6, pandas 2.3.3), in a throwaway
# venv, as (runs × 1 task) columns ``a[:, None]``:
X = [0.9, 0.933, 0.867, 1.0, 0.967]
Y = [0.7, 0.833, 0.9, 0.6, 0.767]
Z = [0.5, 1.0, 0.25, 0.75, 0.0, 0.6, 0.9]
T = [1.0, 1.0, 0.9, 0.9]
#: ``rliable.metrics.aggregate_iqm(a[:, None])``
RLIABLE_IQM = {"X": 0.9333333333333335, "Y": 0.7666666666666666, "Z": 0.6, "T": 0.95}
#: ``rliable.metrics.probability_of_improvement(a[:, None], b[:, None])``
RLIABLE_POI = {("X", "Y"): 0.94, ("Y", "X"): 0.06, ("X", "T"): 0.4, ("T", "X"): 0.6, ("Z", "Y"): 0.34285714285714286,
               ("T", "T"): 0.5}
#: ``rliable.library.get_interval_estimates({k: a[:, None]}, lambda s: np.array([metrics.aggregate_iqm(s)]),
#: reps=200_000, random_state=np.random.RandomState(0))`` (percentile method)
RLIABLE_IQM_CI = {"X": [0.878, 0.989], "Y": [0.6333333333333333, 0.8776666666666667], "Z": [0.27, 0.85]}
#: ``get_interval_estimates({"p": [a[:, None], b[:, None]]}, lambda x, y: np.array([metrics.probability_of_improvement(
#: x, y)]), reps=20_000, random_state=np.random.RandomState(0))`` (StratifiedIndependentBootstrap, percentile)
RLIABLE_POI_CI = {("X", "Y"): [0.76, 1.0], ("Z", "Y"): [0.04285714285714286, 0.6857142857142857],
                  ("X", "T"): [0.075, 0.8]}
#: The bootstrap bounds are percentiles of a statistic on a lattice (steps of 1/35 for Z vs Y): ours (another random
#: stream, 50,000 resamples) must land within this of rliable's.
BOOTSTRAP_TOL = 0.02
SAMPLES = {"X": X, "Y": Y, "Z": Z, "T": T}


def test_iqm_and_probability_of_improvement_equal_rliables() -> None:
    for name, values in SAMPLES.items():
        assert iqm(values) == pytest.approx(RLIABLE_IQM[name], abs=1e-12)
    for (a, b), expected in RLIABLE_POI.items():
        assert probability_of_improvement(SAMPLES[a], SAMPLES[b]) == pytest.approx(expected, abs=1e-12)


def test_bootstrap_intervals_agree_with_rliables() -> None:
    for name, expected in RLIABLE_IQM_CI.items():
        cell = iqm_interval(SAMPLES[name])
        assert cell["reps"] == DEFAULT_REPS and cell["n"] == len(SAMPLES[name])
        assert np.allclose(cell["ci95"], expected, atol=BOOTSTRAP_TOL), (name, cell["ci95"], expected)
    for (a, b), expected in RLIABLE_POI_CI.items():
        cell = improvement_interval(SAMPLES[a], SAMPLES[b])
        assert np.allclose(cell["ci95"], expected, atol=BOOTSTRAP_TOL), (a, b, cell["ci95"], expected)
        assert cell["ci95"][0] <= cell["p"] <= cell["ci95"][1]
    # a seeded generator: the same interval every time, another seed may differ only by the resampling
    assert iqm_interval(Z, seed=3) == iqm_interval(Z, seed=3)


def test_probability_of_improvement_properties() -> None:
    assert probability_of_improvement([0.5, 0.5], [0.5]) == 0.5  # ties count 1/2
    assert probability_of_improvement([1.0], [0.0, 1.0]) == 0.75
    for a, b in ((X, Y), (Z, T), (Y, Z)):
        assert probability_of_improvement(a, b) + probability_of_improvement(b, a) == pytest.approx(1.0)
    assert improvement_interval([1.0, 1.0], [0.0, 0.2])["ci95"] == [1.0, 1.0]  # every pair: X above Y


def test_iqm_of_five_is_the_mean_of_the_middle_three() -> None:
    assert iqm([0.0, 10.0, 0.4, 0.5, 0.6]) == pytest.approx(0.5)
    assert iqm([0.2, 0.9, 0.4]) == pytest.approx(0.5)  # fewer than 4 runs: nothing trimmed
    assert iqm_interval([0.7])["ci95"] == [0.7, 0.7]  # one seed: no spread


def test_pooled_success_counts_every_trial_with_two_intervals() -> None:
    cell = pooled_success([30, 29, 30], [30, 30, 30])
    assert (cell["successes"], cell["trials"], cell["rate"]) == (89, 90, pytest.approx(89 / 90))
    assert cell["clopper_pearson95"] == list(clopper_pearson(89, 90))
    assert cell["wilson95"] == list(wilson(89, 90))
    # Wilson's score interval: 26/30 and 0/30 (closed form, z = 1.959964)
    assert wilson(26, 30) == pytest.approx((0.7031867, 0.9469034), abs=1e-6)
    assert wilson(0, 30) == (0.0, pytest.approx(0.1135134, abs=1e-6)) and wilson(30, 30)[1] == 1.0


@pytest.mark.parametrize("call, name", [
    (lambda: iqm([]), "scores"), (lambda: iqm([0.1, float("nan")]), "scores"), (lambda: iqm("ab"), "scores"),
    (lambda: probability_of_improvement([0.1], []), "y"), (lambda: improvement_interval([0.1], [0.2], reps=0), "reps"),
    (lambda: iqm_interval([0.1], confidence=1.0), "confidence"), (lambda: wilson(31, 30), "successes"),
    (lambda: pooled_success([1, 2], [3]), "aligned"), (lambda: pooled_success([4], [3]), "successes"),
])
def test_bad_input_names_what_was_wrong(call: Any, name: str) -> None:
    with pytest.raises(ConfigError, match=name):
        call()


def _result(successes: list[bool], setting: str = "fixed") -> dict[str, Any]:
    episodes = [{"trial": i, "episode_seed": 100 + i, "success": s} for i, s in enumerate(successes)]
    return {"success_rate": float(np.mean(successes)), "avg_steps_to_success": 50.0, "entered_S_u": 1.0,
            "entered_S_u_hat": 1.0, "episodes": episodes, "setting": setting}


def test_a_study_table_gains_pooled_counts_iqm_and_p_improvement(tmp_path: Path) -> None:
    """Counts come from the episodes (a rate of 2/3 is not rounded from a mean); GUAPO's row compares with every
    baseline, a variant's with the baselines too; a seed without a result is left out; table.md shows them."""
    per_method: dict[str, list[Any]] = {m: [_result([True, False, False]), _result([True, True, False])]
                                        for m in ALL_METHODS}
    per_method["guapo"] = [_result([True, True, True]), _result([True, True, False])]
    per_method["sac"] = [None, _result([False, False, False])]
    per_method["guapo-moving-box"] = [_result([True, True, True], "moved"), _result([True, True, True], "moved")]
    section = robust_section(per_method, reps=2000)
    rows = {r["method"]: r for r in section["rows"]}
    assert seed_counts(per_method["guapo"][1]) == {"successes": 2, "trials": 3, "distinct_trials": 3}
    guapo = rows["guapo"]
    assert guapo["pooled"]["successes"] == 5 and guapo["pooled"]["trials"] == 6
    assert guapo["iqm"]["iqm"] == pytest.approx(5 / 6)
    assert rows["sac"]["n_seeds"] == 1 and rows["sac"]["per_seed"][0] is None and rows["sac"]["pooled"]["trials"] == 3
    assert guapo["improvement"]["sac"]["p"] == 1.0
    # GUAPO (1, 2/3) against (1/3, 2/3): 1 > 1/3, 1 > 2/3, 2/3 > 1/3, 2/3 = 2/3 → (1 + 1 + 1 + 1/2) / 4
    assert guapo["improvement"]["mb-dope"]["p"] == pytest.approx(0.875)
    assert set(guapo["improvement"]) == set(ALL_METHODS) - {"guapo"}
    assert "guapo-moving-box" not in guapo["improvement"] and rows["guapo-moving-box"]["setting"] == "moved"
    assert "improvement" not in rows["sac"] and rows["guapo-moving-box"]["improvement"]["residual"]["p"] == 1.0
    write_table(tmp_path, table_rows(per_method), {"preset": "x", "seeds": [0, 1], "detector": "simulated",
                                                   "eval_trials": 3, ROBUST_KEY: section})
    saved = json.loads((tmp_path / "table.json").read_text())[ROBUST_KEY]
    assert saved["rows"][0]["method"] == ALL_METHODS[0] and saved["bootstrap"]["reps"] == 2000
    md = (tmp_path / "table.md").read_text()
    assert "| GUAPO | 3/3, 2/3 | 5/6 (83.3%) |" in md
    assert "| SAC | –, 0/3 | 0/3 (0.0%) |" in md and "1.00 [1.00, 1.00]" in md
    assert "| GUAPO (box moves every episode) | " in md.split("| Variant |")[1]
