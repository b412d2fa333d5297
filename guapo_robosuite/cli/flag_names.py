"""Library errors in the user's words: the library's names for a value (``vae_path``, ``checkpoint``,
``setting='moved'``) replaced by the flag the user typed (``--vae``, ``--checkpoint``, ``--setting moved``).
"""

from __future__ import annotations

import argparse
import re
from collections.abc import Iterator, Mapping

#: Library names (config fields, function parameters) that differ from the flag of a command (by default a flag
#: ``--x-y`` is named ``x_y`` in the library); :func:`name_flags` rewrites them in error messages.
FIELD_FLAGS: dict[str, dict[str, str]] = {
    "evaluate-perception": {"covariance_scale": "--covariance-scale"},
    "train": {"vae_path": "--vae"},
    "train-vae": {"latent_dim": "--latent", "dataset_path": "--dataset"},
    "train-perception": {"n_train_images": "--images", "n_val_images": "--val-images", "n_val_trials": "--val-trials"},
    "dev explore": {"S_u_half_extents_m": "--S-u-half-extents"},
    "probe-latent": {"vae_path": "--vae"},
}


def name_flags(message: str, flags: Mapping[str, str]) -> str:
    """``message`` (a library error) with the library's names for a value replaced by the user's flags.

    ``flags`` maps a library name to its flag (``{"vae_path": "--vae", "checkpoint": "--checkpoint"}``). Where a name
    stands for the value, it is rewritten: ``name=value`` becomes ``--flag value``; a name with an underscore (an
    identifier, never an English word) becomes ``--flag`` wherever it stands as a word; a plain word (``checkpoint``,
    ``seed``) only after "pass" (``pass checkpoint``) or where it opens a clause about it (at the start of the
    message or after its leading ``'path': ``, ``(``, ``,`` or ``;``, followed by "must", "is not", "has" or ":"), so
    "a checkpoint of method 'guapo'" stays as it is. Quoted text and paths are never touched.
    """
    for name, flag in sorted(flags.items(), key=lambda kv: -len(kv[0])):
        word = re.escape(name)  # "\0" stands for the flag until this name's rules are done
        # name=value, value quoted or bare: "--flag value"
        message = re.sub(rf"(?<![\w.'\-/]){word}=(?:'([^']*)'|([^\s,;:)']+))",
                         lambda m: f"\0 {m.group(1) if m.group(1) is not None else m.group(2)}", message)
        if "_" in name:
            message = re.sub(rf"(?<![\w.'\-/\"]){word}(?![\w'\-/\"=])", "\0", message)
        else:
            message = re.sub(rf"\b(pass (?:no )?){word}\b(?![\-'/\"=])", "\\g<1>\0", message)
            message = re.sub(rf"(^'[^']*': |^|[(;,] ?){word}(?=(?: must| is not| has|:) )", "\\g<1>\0", message)
        message = message.replace("\0", flag)
    return message


def _leaf_commands(parser: argparse.ArgumentParser, prefix: str = "") -> Iterator[tuple[str, argparse.ArgumentParser]]:
    """``("train", parser)``, ..., ``("dev bench env", parser)``: every subcommand that runs something."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                inner = list(_leaf_commands(sub, f"{prefix}{name} "))
                yield from inner or [(f"{prefix}{name}", sub)]


def config_field_names(message: str, flags: Mapping[str, str]) -> str:
    """``message`` with a config's qualified field name (``EstimatorConfig.covariance_scale``, as
    :mod:`guapo_robosuite.config` names a field) shortened to the field where a flag stands for it."""

    def shorten(m: re.Match[str]) -> str:
        leaf = m.group(0).rsplit(".", 1)[-1]
        return leaf if leaf in flags else m.group(0)

    return re.sub(r"\b[A-Z]\w*Config(?:\.\w+)+", shorten, message)


def record_flag_names(parser: argparse.ArgumentParser) -> None:
    """Give each subcommand its ``flag_names`` (library name -> flag) for :func:`name_flags`."""
    for command, sub in _leaf_commands(parser):
        flags = {a.dest: next(o for o in a.option_strings if o.startswith("--"))
                 for a in sub._actions if any(o.startswith("--") for o in a.option_strings) and a.dest != "help"}
        sub.set_defaults(flag_names={**flags, **FIELD_FLAGS.get(command, {})})


__all__ = ["FIELD_FLAGS", "config_field_names", "name_flags", "record_flag_names"]
