"""The one resume/force rule of every trainer and job: fresh start, resume, or refusal.

A run writes its result to ``output`` and keeps what it needs to continue after an interruption in ``state`` (the
β-VAE's ``<out>.partial.pt``, a SAC run's folder, a demo file that is appended to, ...). Given the flags
``resume`` and ``force`` it starts as follows (:func:`decide_start`):

1. ``resume`` and ``state`` exists: **resume** — the caller then reads the saved identity of the run (its config,
   as a JSON-able dict) and :func:`check_identity` refuses it if it differs from this run's;
2. ``output`` exists and not ``force``: **refuse** (:class:`OutputExistsError`: pass ``--force`` to overwrite it);
3. ``state`` exists: **refuse** unless ``force`` (pass ``--resume`` to continue it, or ``--force`` to start over);
   with ``force`` a **fresh** start that discards the state first;
4. otherwise a **fresh** start.

So an interrupted run is never thrown away, nor a finished output overwritten, without a flag that says so, and a
run is continued only with the identity it was started with. Every refusal names the path and the flag that
overrides it; every identity mismatch names the path and each differing key as ``key: saved A vs now B``.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Collection, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from guapo_robosuite.errors import ConfigError, OutputExistsError

RESUME_FLAG = "--resume"
FORCE_FLAG = "--force"


@dataclass(frozen=True)
class StartDecision:
    """How a run starts: continue from its saved state, or fresh (after deleting the saved state if ``discard_state``)."""

    resume: bool
    """Continue from the saved ``state`` (its identity still to be checked by the caller)."""
    discard_state: bool = False
    """A fresh start over an existing ``state`` (``force``): the caller deletes it first."""


def decide_start(
    output: str | os.PathLike[str] | None,
    state: str | os.PathLike[str],
    *,
    resume: bool,
    force: bool,
    state_exists: bool | None = None,
    state_holds: str = "an interrupted run for this output",
    force_flag: str | None = FORCE_FLAG,
) -> StartDecision:
    """Apply the rule of the module docstring; raises :class:`OutputExistsError` for a refusal.

    Args:
        output: the run's final output, or None where the state is the output (a SAC run folder, a demo file).
        state: the resume file or folder.
        resume, force: the run's flags.
        state_exists: whether ``state`` holds a run (default: ``state`` exists; a folder passes "is not empty").
        state_holds: what ``state`` holds, for the message (``'<state>' holds <state_holds>; pass --resume ...``).
        force_flag: the flag that overrides a refusal, or None where the run has none (then ``force`` must be
            False and the message offers only ``--resume``).
    """
    out = None if output is None else Path(output)
    st = Path(state)
    has_state = st.exists() if state_exists is None else state_exists
    if resume and has_state:
        return StartDecision(resume=True)
    if out is not None and out.exists() and not force:
        override = f"pass {force_flag} to overwrite it" if force_flag else "choose another path"
        if resume:
            raise OutputExistsError(
                f"output {str(out)!r} exists and there is no interrupted run ({st.name}) to resume; {override}"
            )
        raise OutputExistsError(f"output {str(out)!r} exists; {override}")
    if has_state:
        if not force:
            also = f" or {force_flag} to start over" if force_flag else ""
            raise OutputExistsError(f"{str(st)!r} holds {state_holds}; pass {RESUME_FLAG} to continue it{also}")
        return StartDecision(resume=False, discard_state=True)
    return StartDecision(resume=False)


def identity_hash(identity: Mapping[str, Any]) -> str:
    """SHA-256 of the identity's canonical JSON (keys sorted): equal hashes mean equal identities."""
    return hashlib.sha256(json.dumps(identity, sort_keys=True).encode()).hexdigest()


def identity_differences(
    saved: Mapping[str, Any], given: Mapping[str, Any], ignore: Collection[str] = ()
) -> list[str]:
    """``"key: saved A vs now B"`` for each key (but ``ignore``) whose values differ, sorted by key.

    A key whose saved and given values are both mappings is compared field by field, as ``key.field``.
    A key missing on one side shows as ``<missing>``.
    """
    missing = "<missing>"
    out: list[str] = []
    for key in sorted(set(saved) | set(given)):
        if key in ignore:
            continue
        a, b = saved.get(key, missing), given.get(key, missing)
        if isinstance(a, Mapping) and isinstance(b, Mapping):
            out += [f"{key}.{d}" for d in identity_differences(a, b)]
        elif a != b:
            out.append(f"{key}: saved {a!r} vs now {b!r}")
    return out


def check_identity(
    saved: Mapping[str, Any],
    given: Mapping[str, Any],
    where: str | os.PathLike[str],
    *,
    what: str = "config",
    remedy: str = f"resume with the same settings, or rerun without {RESUME_FLAG} and with {FORCE_FLAG} to start over",
    ignore: Collection[str] = (),
) -> None:
    """Refuse to resume ``where`` when the saved identity differs from this run's (``ignore``'s keys aside).

    Raises :class:`ConfigError` ``"cannot resume '<where>': it was written with another <what> (<differences>);
    <remedy>"``, the differences as :func:`identity_differences` lists them.
    """
    differ = identity_differences(saved, given, ignore)
    if differ:
        raise ConfigError(
            f"cannot resume {str(where)!r}: it was written with another {what} ({'; '.join(differ)}); {remedy}"
        )
