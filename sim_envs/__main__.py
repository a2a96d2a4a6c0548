import sys

from sim_envs.cli import main

sys.exit(main())
