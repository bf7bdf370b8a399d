"""``python -m insgps_ros.cli``: the same as the ``insgps`` console script."""

import sys

try:
    from insgps_ros.cli import main
except KeyboardInterrupt:          # Ctrl-C while Python imports the package: nothing written yet
    sys.exit(130)

sys.exit(main())
