import sys

from scpg.cli import main

sys.exit(main())
