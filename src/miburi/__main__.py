import sys

from miburi.cli.main import main

sys.exit(main())
