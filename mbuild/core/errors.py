"""One error type for everything a user can get wrong: it names the file, the key and what was expected."""

from __future__ import annotations

import re


class MbuildError(Exception):
    """A problem with the user's input. The CLI prints it without a traceback and exits with code 2."""

    MAX_LEN = 2000  # an error message stays readable whatever the input put into it

    def __init__(self, message: str, file: str | None = None, key: str | None = None):
        message = str(message)
        if len(message) > self.MAX_LEN:
            message = message[: self.MAX_LEN] + f"... ({len(message)} characters)"
        if key is not None and len(str(key)) > 400:
            key = str(key)[:400] + "..."
        self.message = message
        self.file = str(file) if file is not None else None
        self.key = key
        super().__init__(self.format())

    def __reduce__(self):  # rebuilt whole (file and key too) when raised in the build's worker process
        return (type(self), (self.message, self.file, self.key))

    def format(self) -> str:
        where = ": ".join(part for part in (self.file, self.key) if part)
        return f"{where}: {self.message}" if where else self.message


ENGINE_MESSAGE_MAX = 300


def engine_message(e: BaseException) -> str:
    """The first line of an engine's error (a header ending in ':' joined to the next), bounded."""
    lines = [ln.strip() for ln in str(e).splitlines() if ln.strip()] or [type(e).__name__]
    msg = lines[0]
    for ln in lines[1:]:
        if not msg.endswith(":"):
            break
        msg = f"{msg} {ln}"
    msg = re.sub(r"^std::exception in '.*?':\s*", "", msg)
    msg = re.sub(r"SimTK Exception thrown at \S+:\d+:\s*", "", msg)
    msg = " ".join(msg.split())
    if len(msg) > ENGINE_MESSAGE_MAX:
        msg = msg[:ENGINE_MESSAGE_MAX] + "..."
    return msg
