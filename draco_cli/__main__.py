import sys

from draco_cli.cli.app import main

sys.exit(main())
