import sys

from pastex.cli import main

sys.exit(main())
