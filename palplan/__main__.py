import sys

from palplan.cli import main

sys.exit(main())
