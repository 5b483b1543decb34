import sys

from hypoflow.cli.main import main

sys.exit(main())
