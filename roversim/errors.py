"""The exception types for a user's mistake (``ConfigError``; ``PluginError``, a plugin of theirs
that misbehaved when called).

``ConfigError`` carries the file, the key path, the bad value and what is allowed; the CLI prints
it as one line on stderr and exits with status 2, never a traceback.
"""

from __future__ import annotations

from typing import Any


class ConfigError(Exception):
    """Bad user input: a scenario key, a command-line value or an input file."""

    def __init__(self, message: str, *, file: str | None = None, key: str | None = None,
                 value: Any = None, allowed: str | None = None) -> None:
        self.message = message
        self.file, self.key, self.value, self.allowed = file, key, value, allowed
        parts = [p for p in (file, key) if p]
        where = ": ".join(parts)
        text = message
        if value is not None:
            text += f" (got {value!r})"
        if allowed:
            text += f"; allowed: {allowed}"
        super().__init__(f"{where}: {text}" if where else text)

    def with_file(self, file: str) -> "ConfigError":
        """The same error, naming ``file`` if it named no file yet."""
        if self.file:
            return self
        return ConfigError(self.message, file=file, key=self.key, value=self.value,
                           allowed=self.allowed)


class PluginError(ConfigError):
    """A user's registration plugin misbehaved when called: it raised, or returned something
    that is not a pose (wrong shape or type, non-finite) or not a verdict. A ConfigError, so the
    CLI reports it as one line and exit status 2; a study records it in the trial's row."""
