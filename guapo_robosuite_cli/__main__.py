"""``python -m guapo_robosuite_cli``: the ``guapo`` command."""

import sys

from guapo_robosuite_cli import main

sys.exit(main())
