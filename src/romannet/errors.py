"""The one exception type the command line turns into a one-line error message."""


class RomannetError(Exception):
    """Bad input or a state the user can fix: the message is one line that names the problem."""
