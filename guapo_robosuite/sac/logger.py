"""An SB3 logger that writes nothing, for models that are only updated (benchmarks, tests, the naive pipeline).

SB3's ``configure(None, formats)``, and ``learn()`` on a model that has no logger set, each create an empty
``SB3-<date>`` folder in the system's temp directory (``stable_baselines3.common.logger.configure``), which nothing
removes. :func:`silent_logger` is SB3's own :class:`~stable_baselines3.common.logger.Logger` with no folder and no
output format: it records nothing and creates nothing.
"""

from __future__ import annotations

from typing import Any


def silent_logger() -> Any:
    """SB3's ``Logger(folder=None, output_formats=[])``: set it on a model (``model.set_logger``) before ``learn``
    or ``train`` so that SB3 neither prints nor creates a folder."""
    from stable_baselines3.common.logger import Logger

    return Logger(folder=None, output_formats=[])
