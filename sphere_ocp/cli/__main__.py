"""``python -m sphere_ocp.cli``: the ``sphere-ocp`` command."""

import sys

from sphere_ocp.cli import main

sys.exit(main())
