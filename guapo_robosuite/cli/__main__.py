"""``python -m guapo_robosuite.cli``: the ``guapo`` command without the launcher's quieted imports."""

import sys

from guapo_robosuite.cli import main

sys.exit(main())
