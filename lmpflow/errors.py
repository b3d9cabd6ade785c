"""The errors a user sees as one line (the CLI's exit code 2), not as a traceback."""


class ConfigError(ValueError):
    """A scene description that cannot run; the message names key, value and allowed range."""


class DamagedFileError(ConfigError):
    """A file lmpflow wrote that is missing, truncated or corrupted; the message names the file
    and what is wrong with it (the CLI reports it like a bad input, on one line)."""


class ForeignFilesError(ConfigError):
    """A folder lmpflow was asked to clear or replace holds files lmpflow did not write; the
    message names them (nothing was removed)."""
