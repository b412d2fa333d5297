"""The file-and-resume layer: every artefact of the package is written through here.

* :mod:`~guapo_robosuite.io.atomic` — crash-safe writes (temporary file + rename) and the refusal to overwrite.

This package sits below every other layer: it imports only :mod:`guapo_robosuite.errors` and the standard library
(numpy or torch where a function needs them, lazily), so any module may use it.
"""
