"""Evaluation of a method on PegInHole: the per-trial records and the paper's Table I metrics.

For each trial the env is re-seeded from ``(seed, trial)``, reset, and the method acts until
success or the horizon. The metrics are those of Table I (§V-B):

* ``success_rate``: the fraction of trials whose peg tip reached S_g;
* ``avg_steps_to_success``: mean steps over the successful trials (None if there were none);
* ``entered_S_u`` / ``entered_S_u_hat``: the fraction of trials whose peg tip was ever inside S_u
  (resp. Ŝ_u; None when the method has no estimate Ŝ_u);
* ``distinct_trials``: how many trials differ (start tip, steps, final tip). Each trial starts from its own
  pose (``PegInHoleConfig.init_qpos_noise_rad``), so a fixed box, a localised goal and a deterministic policy
  still give distinct trials.

What π_RL did (:mod:`~guapo_robosuite.experiments.trial_trace`): each trial records where a failure ended
(``end``: wedged, parked or outside Ŝ_u) and the first ``trace_trials`` trials the tip's path (``tip_path``); the
evaluation sums them as ``rl_steps_per_success``, ``rl_step_share`` and ``failure_ends``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from tqdm import tqdm

from guapo_robosuite.compat import fresh_observations
from guapo_robosuite.controllers.attractor import Attractor
from guapo_robosuite.controllers.scripted import MBPolicy
from guapo_robosuite.environments.peg_in_hole import PegInHole
from guapo_robosuite.environments.perception import DETECTORS, EnvPerception
from guapo_robosuite.environments.tasks import task_attractor_config, task_name_of
from guapo_robosuite.errors import ConfigError
from guapo_robosuite.experiments.method import EvaluationConfig, Method
from guapo_robosuite.experiments.trial_trace import TipTrace, rl_summary, trial_end
from guapo_robosuite.methods import LEARNED_METHODS, REGISTRY, method_spec
from guapo_robosuite.perception.metrics import trial_record
from guapo_robosuite.seeding import episode_seed


def scripted_method(name: str, random_actions: bool, perceive: bool) -> Callable[[PegInHole, str], Method]:
    """MB-Perfect / MB-Rand-Perfect (true hole) and MB-DOPE / MB-Rand-DOPE (the estimate μ̂_hole), §V-A, as a factory
    (env, detector name) → :class:`Method`. With ``random_actions``, π_MB injects N(0, σ² I₃) displacements, σ the
    task's ``PegInHoleConfig.scripted_noise_std_m`` (metres)."""

    def build(env: PegInHole, detector: str) -> Method:
        attractor = Attractor(task_attractor_config(env.config))  # the task's alignment tolerance
        sigma = env.config.scripted_noise_std_m if random_actions else 0.0
        policy = MBPolicy(np.zeros(3), attractor=attractor, noise_std_m=sigma)
        method = Method(name, policy, lambda env, seed: None)
        if perceive:
            method.perception = EnvPerception(env, detector)

        def setup(env: PegInHole, episode_seed: int) -> None:
            policy.seed(episode_seed)
            if method.perception is None:
                policy.set_target(env.hole_pos_world)
                return
            method.perception.reseed(episode_seed)
            estimate = method.perception.estimate(env)
            method.last_estimate = estimate
            env.set_S_u_hat(estimate.S_u_hat)
            policy.set_target(estimate.mu_hole_world)

        method.setup = setup
        return method

    return build


#: Scripted method name (as ``guapo evaluate --method`` takes it) → factory(env, detector name), from the registry:
#: the task's DOPE-sized random actions where ``MethodSpec.random_actions``, perception where ``MethodSpec.perceives``.
METHODS: dict[str, Callable[[PegInHole, str], Method]] = {
    s.name: scripted_method(s.name, s.random_actions, perceive=s.perceives)
    for s in REGISTRY if not s.learned
}


#: The detector of the scripted methods that perceive when none is named (the learned methods default to the one
#: they were trained with, stored in their checkpoint).
DEFAULT_SCRIPTED_DETECTOR = "simulated"


def make_method(
    name: str,
    env: PegInHole,
    detector: str | None = None,
    checkpoint: str | None = None,
    setting: str = "fixed",
) -> Method:
    """The method called ``name``; :class:`ConfigError` lists the known names otherwise.

    Learned methods are loaded from ``checkpoint`` (a ``guapo train`` output folder) and evaluated in ``setting``,
    one of :data:`~guapo_robosuite.experiments.method.SETTINGS`: ``"fixed"`` (the training box pose, localisation
    carried over), ``"perceive"`` (the training box pose, perception every trial) or ``"moved"``. ``detector``
    ``None`` means the detector the checkpoint was trained with for the learned methods, and
    :data:`DEFAULT_SCRIPTED_DETECTOR` for the scripted ones.
    """
    spec = method_spec(name)
    if detector is not None and detector not in DETECTORS:
        raise ConfigError(f"unknown detector {detector!r}; choose one of {list(DETECTORS)}")
    if spec.learned:
        if checkpoint is None:
            raise ConfigError(f"method {name!r} is trained: pass checkpoint (the `guapo train` output folder)")
        from guapo_robosuite.experiments.learned_methods import load_learned_method

        return load_learned_method(name, checkpoint, env, detector, setting=setting)  # type: ignore[arg-type]
    if checkpoint is not None:
        raise ConfigError(f"method {name!r} is scripted: pass no checkpoint")
    return METHODS[name](env, DEFAULT_SCRIPTED_DETECTOR if detector is None else detector)


def run_episode(env: PegInHole, method: Method, seed: int, trace: bool = False) -> dict[str, Any]:
    """One trial: reseed, reset, set up the method, act until done. Returns the trial record, with ``end`` (where a
    failure ended) and, if ``trace``, ``tip_path`` (:mod:`~guapo_robosuite.experiments.trial_trace`)."""
    env.reseed(seed)
    obs = env.reset()
    method.policy.reset()
    method.last_estimate = None
    method.setup(env, seed)
    obs = fresh_observations(env)  # setup may have moved the box
    start_tip = env.peg_tip_pos_world
    entered_s_u = entered_s_u_hat = False
    info: dict[str, Any] = env.task_info()
    steps = 0
    done = False
    path = TipTrace(env) if trace else None
    rl_count = method.rl_steps
    while not done:
        rl_before = 0 if rl_count is None else rl_count()
        action = method.policy.predict(obs)
        obs, _, done, info = env.step(action)
        steps += 1
        entered_s_u |= bool(info["in_S_u"])
        entered_s_u_hat |= bool(info["in_S_u_hat"])
        if path is not None:
            path.add(rl_count is not None and rl_count() > rl_before)
    success = bool(info["is_success"])
    record: dict[str, Any] = {"end": trial_end(env, success)}
    if path is not None:
        record["tip_path"] = path.record()
    if method.last_estimate is not None:
        est = method.last_estimate
        record["perception"] = trial_record(est, env.hole_pos_world, env.S_u)
    if method.episode_stats is not None:
        record.update(method.episode_stats())
    return {
        **record,
        "episode_seed": seed,
        "success": success,
        "steps": steps,
        "entered_S_u": entered_s_u,
        "entered_S_u_hat": entered_s_u_hat if env.S_u_hat is not None else None,
        "start_tip_pos_world": start_tip.tolist(),
        "final_tip_pos_world": env.peg_tip_pos_world.tolist(),
        "final_tip_to_hole_m": float(np.linalg.norm(env.peg_tip_pos_world - env.hole_pos_world)),
        "sim_unstable": info.get("sim_unstable"),
        "box_pos_world": env.box_pos_world.tolist(),
        "box_yaw_rad": env.box_yaw_rad,
    }


def distinct_trials(episodes: list[dict[str, Any]]) -> int:
    """How many trials differ: distinct (start tip, steps, final tip) at 0.1 mm, so repeats of one episode count once."""

    def key(e: dict[str, Any]) -> tuple[Any, ...]:
        tips = (e.get("start_tip_pos_world"), e.get("final_tip_pos_world"))
        return (e["steps"], *(None if t is None else tuple(np.round(np.asarray(t, dtype=np.float64), 4)) for t in tips))

    return len({key(e) for e in episodes})


def summarize(
    method: str, trials: int, seed: int, episodes: list[dict[str, Any]], detector: str | None = None
) -> dict[str, Any]:
    """The evaluation JSON: Table I metrics over ``episodes``, π_RL's sums (``rl_steps_per_success``,
    ``rl_step_share``, ``failure_ends``: :func:`~guapo_robosuite.experiments.trial_trace.rl_summary`) plus the
    records themselves.

    Methods with perception also get ``detector`` and ``perception_failures`` (trials whose estimate
    failed and fell back to the wide prior region).
    """
    successes = [e for e in episodes if e["success"]]
    hat = [e["entered_S_u_hat"] for e in episodes if e["entered_S_u_hat"] is not None]
    perceived = [e["perception"] for e in episodes if "perception" in e]
    extra: dict[str, Any] = {}
    if perceived:
        extra = {"detector": detector, "perception_failures": sum(p["failed"] for p in perceived)}
    return {
        "method": method,
        "trials": trials,
        "seed": seed,
        **extra,
        "success_rate": len(successes) / len(episodes),
        "avg_steps_to_success": float(np.mean([e["steps"] for e in successes])) if successes else None,
        "entered_S_u": float(np.mean([e["entered_S_u"] for e in episodes])),
        "entered_S_u_hat": float(np.mean(hat)) if len(hat) == len(episodes) else None,
        "sim_unstable_episodes": sum(e.get("sim_unstable") is not None for e in episodes),
        "distinct_trials": distinct_trials(episodes),
        **rl_summary(episodes),
        "episodes": episodes,
    }


def evaluate(
    method: str,
    trials: int = EvaluationConfig.trials,
    seed: int = EvaluationConfig.seed,
    env: PegInHole | None = None,
    env_kwargs: dict[str, Any] | None = None,
    progress: bool = True,
    detector: str | None = None,
    checkpoint: str | None = None,
    setting: str = EvaluationConfig.setting,
    trace_trials: int = EvaluationConfig.trace_trials,
) -> dict[str, Any]:
    """Evaluate ``method`` on ``trials`` episodes; see the module docstring for the metrics. The defaults are
    :class:`~guapo_robosuite.experiments.method.EvaluationConfig`'s.

    ``detector`` (``"simulated"`` or ``"learned"``) is used by the methods that run perception; ``None`` (the
    default) is the detector a learned method was trained with (its checkpoint's) and ``"simulated"`` for the
    scripted methods. ``checkpoint`` and ``setting`` are used by the learned methods (see :func:`make_method`).
    The result names the detector used (``"detector"``) for every method that perceives and every learned method.
    The first ``trace_trials`` trials (0: none) record the tip's path (``tip_path``).
    """
    if not isinstance(trials, int) or isinstance(trials, bool) or trials < 1:
        raise ConfigError(f"trials must be a positive integer, got {trials!r}")
    if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
        raise ConfigError(f"seed must be a non-negative integer, got {seed!r}")
    if not isinstance(trace_trials, int) or isinstance(trace_trials, bool) or trace_trials < 0:
        raise ConfigError(f"trace_trials must be a non-negative integer, got {trace_trials!r}")
    own_env = env is None
    if env is None:
        from guapo_robosuite.environments.make import make_peg_in_hole

        kwargs = dict(env_kwargs or {})  # may name the arm ({"robots": "Sawyer"}) and the task ({"task": "tight"})
        if method in LEARNED_METHODS and checkpoint is not None and "task" not in kwargs and "task_config" not in kwargs:
            from guapo_robosuite.experiments.learned_methods import checkpoint_env_kwargs

            kwargs = {**checkpoint_env_kwargs(checkpoint, method), **kwargs}  # a trained run: evaluated in its own env
        env = make_peg_in_hole(**{"use_wrist_camera": method in LEARNED_METHODS, **kwargs})
    episodes = []
    try:
        runner = make_method(method, env, detector, checkpoint, setting)
        bar = tqdm(range(trials), desc=f"evaluate {method}", unit="trial", disable=not progress)
        for trial in bar:
            record = run_episode(env, runner, episode_seed(seed, trial), trace=trial < trace_trials)
            episodes.append({"trial": trial, **record})
            bar.set_postfix(success=f"{np.mean([e['success'] for e in episodes]):.2f}")
    finally:
        if own_env:
            env.close_renderers()
            env.close()
    used = runner.perception.detector_name if runner.perception is not None else None
    result = summarize(method, trials, seed, episodes, used)
    result["task"] = task_name_of(env.config)
    if method in LEARNED_METHODS:
        result["checkpoint"] = str(checkpoint)
        result["setting"] = setting
        result["detector"] = used
    return result


def format_table(results: list[dict[str, Any]]) -> str:
    """A plain-text Table I of evaluation results (one column per method)."""

    def pct(v: float | None) -> str:
        return "n/a" if v is None else f"{100 * v:.1f}%"

    rows = [
        ("Success rate", [pct(r["success_rate"]) for r in results]),
        ("Avg. steps to success", ["n/a" if r["avg_steps_to_success"] is None else f"{r['avg_steps_to_success']:.1f}" for r in results]),
        ("In S_u", [pct(r["entered_S_u"]) for r in results]),
        ("In S_u_hat", [pct(r["entered_S_u_hat"]) for r in results]),
    ]
    header = ["", *[r["method"] for r in results]]
    widths = [max(len(header[0]), *(len(name) for name, _ in rows))] + [
        max(len(header[i + 1]), *(len(cells[i]) for _, cells in rows)) for i in range(len(results))
    ]
    lines = ["  ".join(h.ljust(w) for h, w in zip(header, widths))]
    lines.append("  ".join("-" * w for w in widths))
    for name, cells in rows:
        lines.append("  ".join(c.ljust(w) for c, w in zip([name, *cells], widths)))
    return "\n".join(lines)
