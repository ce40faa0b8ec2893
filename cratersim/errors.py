"""User-facing errors: the CLI turns each into a message and an exit status, never a traceback."""


class CratersimError(Exception):
    exit_code = 1


class DeckError(CratersimError):
    """Bad input: a deck, an override, a command-line value (exit status 2)."""
    exit_code = 2


class FileFormatError(CratersimError):
    """A file that is missing, truncated, foreign or of an unknown format version (exit status 2)."""
    exit_code = 2


class OutputExistsError(CratersimError):
    """An output would be overwritten without --force (exit status 2)."""
    exit_code = 2


class StabilityError(CratersimError):
    """The stability guard stopped the run (exit status 3)."""
    exit_code = 3


class Interrupted(CratersimError):
    """SIGINT/SIGTERM: a checkpoint was written (exit status 130)."""
    exit_code = 130
