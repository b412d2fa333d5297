"""``guapo reproduce``: the paper's study end to end (see :mod:`.driver`)."""

from guapo_robosuite.experiments.study.driver import (
    PRESETS,
    JobSpec,
    StudyPreset,
    get_preset,
    plan_jobs,
    reproduce,
    run_job,
    summary_lines,
)

__all__ = ["PRESETS", "JobSpec", "StudyPreset", "get_preset", "plan_jobs", "reproduce", "run_job", "summary_lines"]
