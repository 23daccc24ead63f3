"""User-facing errors.

Everything that is the user's fault (a bad option, a malformed controller file,
a disconnected shape) raises :class:`MhpsimError`.  The command line turns it into
one line on stderr and exit status 2; library users can catch it.
"""


class MhpsimError(ValueError):
    """Bad input: the message names the offending value."""
