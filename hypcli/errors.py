"""Errors that the CLI turns into one line on stderr and a non-zero exit."""


class HypError(Exception):
    """A problem with the user's input or files, reported without a traceback."""


class DatasetError(HypError):
    """A dataset file is missing, unreadable or does not follow the schema."""
