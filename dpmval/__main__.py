import sys

from dpmval.cli import main

sys.exit(main())
