import sys

from passivearm.cli import main

sys.exit(main())
