"""User-facing errors.

Everything that is the user's fault (a bad option, a malformed controller file,
a disconnected shape) raises :class:`MhpsimError`.  The command line turns it into
one line on stderr and exit status 2; library users can catch it.  The public API
(:mod:`mhpsim.api`) raises :class:`ArgumentError`, a subclass that also names the
argument in its ``argument`` attribute.
"""


class MhpsimError(ValueError):
    """Bad input: the message names the offending value."""


class ArgumentError(MhpsimError):
    """A bad argument of a public API call; ``argument`` is its name."""

    def __init__(self, argument: str, message: str):
        super().__init__(f"{argument}: {message}")
        self.argument = argument
