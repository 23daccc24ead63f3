"""``python -m mhpsim`` is the ``mhpsim`` command."""
import sys

from mhpsim.cli import main

sys.exit(main())
