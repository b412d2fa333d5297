"""The file-and-resume layer: every artefact of the package is written, headed, resumed and traced through here.

* :mod:`~guapo_robosuite.io.atomic` — crash-safe writes (temporary file + rename) and the refusal to overwrite.
* :mod:`~guapo_robosuite.io.header` — the one versioned header ``{"format": name, "format_version": int}``.
* :mod:`~guapo_robosuite.io.resume` — the one rule that decides fresh start, resume or refusal for a run, and the
  one message for a run resumed with another identity.
* :mod:`~guapo_robosuite.io.provenance` — file hashes, library versions and the git commit that runs record.

This package sits below every other layer: it imports only :mod:`guapo_robosuite.errors` and the standard library
(numpy or torch where a function needs them, lazily), so any module may use it.
"""
