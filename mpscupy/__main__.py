import sys

from mpscupy.cli import main

sys.exit(main())
