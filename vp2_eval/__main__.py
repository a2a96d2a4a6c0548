import sys

from vp2_eval.cli import main

sys.exit(main())
