import sys

from adaworld_robot.cli import main

sys.exit(main())
