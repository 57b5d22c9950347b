import sys

from mr_halfcar_ros.offline.montecarlo.cli import main

sys.exit(main())
