"""`python -m mr_halfcar_ros.offline.reproduce`: the command. Everything it pickles
(MR_HALFCAR_REPRODUCE_DUMP) belongs to the package's modules, never to __main__, so a dump
stays loadable by report_from_dump."""
import sys

from mr_halfcar_ros.offline.reproduce.cli import main

sys.exit(main())
