import sys

from hypoflow.cli import main

sys.exit(main())
