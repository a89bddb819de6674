"""User-facing errors: the CLI prints these as one line and exits non-zero."""


class QuadinspectError(Exception):
    """A problem with the user's input (file, argument, map) that the user can fix.

    The message must name the offending thing (file path, argument, value) and what is wrong.
    """
