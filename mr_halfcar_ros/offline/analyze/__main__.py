"""`python -m mr_halfcar_ros.offline.analyze`: the same as `mr-halfcar-analyze`."""
import sys

from mr_halfcar_ros.offline.analyze.cli import main

sys.exit(main())
