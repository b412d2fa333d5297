"""``guapo reproduce``: the paper's study end to end — Table I, Fig. 4, generalisation and videos (§V).

**Jobs.** A study with preset P and K seeds is a set of jobs, each a :class:`JobSpec` run by :func:`run_job`
(a picklable top-level function, so a process pool or a Ray cluster can run it):

=====================  =================================================================  ===================
job id                 what it does                                                        needs
=====================  =================================================================  ===================
``vae``                collect P.vae_demo_episodes scripted demos, train the β-VAE          —
``<learned>-seed<k>``  train GUAPO / SAC / Residual (P's schedule, training seed k), then   ``vae``
                       evaluate P.eval_trials trials at the training box pose ("fixed",
                       Table I), as many there with perception every trial ("perceive")
                       and P.generalisation_trials at new poses ("moved")
``<scripted>-seed<k>`` evaluate MB-Perfect, MB-DOPE, MB-Rand-Perfect, MB-Rand-DOPE            —
``generalisation-      the trained method at box positions outside the training range      ``<learned>-seed<k>``
<learned>-seed<k>``    (P.generalisation_box_*_range_m, no retraining)
``video-guapo-seed0``  GIFs of GUAPO's first P.video_episodes evaluation trials             ``guapo-seed0``
=====================  =================================================================  ===================

A *variant* row (``variants=``, :mod:`~guapo_robosuite.experiments.rows`; for example ``guapo-paper-sac``, GUAPO
with the paper's SAC exploration) adds ``<variant>-seed<k>`` and ``generalisation-<variant>-seed<k>`` jobs, run
like its method's with the variant's ``TrainConfig`` changes.

The modules, one job each: :mod:`.preset` (the schedule, :class:`StudyPreset` and :data:`PRESETS`), :mod:`.plan`
(the jobs, their order and seeds), :mod:`.jobs` (running one job in a worker), :mod:`.records` (the folder's job
records, resume and identity), :mod:`.report` (the tables and figures from the records), :mod:`.manifest`
(``manifest.json``), :mod:`.stop` (Ctrl-C, answered by the driver's loop) and :mod:`.driver` (:func:`reproduce`, the
folder's files).
"""

from typing import TYPE_CHECKING

from guapo_robosuite.lazy import lazy_exports

if TYPE_CHECKING:
    from guapo_robosuite.experiments.study.driver import reproduce, summary_lines
    from guapo_robosuite.experiments.study.jobs import learned_train_config, run_job
    from guapo_robosuite.experiments.study.plan import (
        EVAL_SEED_BASE,
        GENERALISATION_SEED_BASE,
        VAE_COLLECTION_SEED,
        JobSpec,
        plan_jobs,
    )
    from guapo_robosuite.experiments.study.preset import PRESETS, StudyPreset, get_preset

#: The re-exported names and their modules, imported on first use (:mod:`guapo_robosuite.lazy`).
__getattr__ = lazy_exports(__name__, {
    "reproduce": "driver", "summary_lines": "driver", "learned_train_config": "jobs", "run_job": "jobs",
    "EVAL_SEED_BASE": "plan", "GENERALISATION_SEED_BASE": "plan", "VAE_COLLECTION_SEED": "plan", "JobSpec": "plan",
    "plan_jobs": "plan", "PRESETS": "preset", "StudyPreset": "preset", "get_preset": "preset",
})

__all__ = [
    "EVAL_SEED_BASE", "GENERALISATION_SEED_BASE", "PRESETS", "VAE_COLLECTION_SEED", "JobSpec", "StudyPreset",
    "get_preset", "learned_train_config", "plan_jobs", "reproduce", "run_job", "summary_lines",
]
