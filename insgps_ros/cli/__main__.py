"""``python -m insgps_ros.cli``: the same as the ``insgps`` console script."""

import sys

from insgps_ros.cli import main

sys.exit(main())
