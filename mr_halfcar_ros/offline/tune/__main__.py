"""python -m mr_halfcar_ros.offline.tune: the same as mr-halfcar-tune."""
import sys

from mr_halfcar_ros.offline.tune import main

sys.exit(main())
