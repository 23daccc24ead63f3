"""``python -m mhpsim`` is the ``mhpsim`` command."""
from mhpsim.cli import entry

entry()
