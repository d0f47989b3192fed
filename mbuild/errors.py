"""One error type for everything a user can get wrong: it names the file, the key and what was expected."""

from __future__ import annotations


class MbuildError(Exception):
    """A problem with the user's input. The CLI prints it without a traceback and exits with code 2."""

    def __init__(self, message: str, file: str | None = None, key: str | None = None):
        self.message = message
        self.file = str(file) if file is not None else None
        self.key = key
        super().__init__(self.format())

    def format(self) -> str:
        where = ": ".join(part for part in (self.file, self.key) if part)
        return f"{where}: {self.message}" if where else self.message
