"""The build stamp: `.mbuild-stamp` in every folder mbuild writes, holding a hash of the inputs,
whether validation passed and [size, sha256] of every file written. One definition for the writer
(`mbuild build`), the up-to-date check and the folder checks (`validate`, `analyse`)."""

from __future__ import annotations

import json
from pathlib import Path, PurePosixPath

from mbuild.core.errors import MbuildError, engine_message

STAMP = ".mbuild-stamp"
STAMP_SCHEMA = "mbuild-stamp/2"


def read_stamp(out: Path) -> dict | None:
    """The stamp of the build in `out` (None if missing, unreadable or of an older format)."""
    try:
        doc = json.loads((out / STAMP).read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(doc, dict) or doc.get("schema") != STAMP_SCHEMA or not isinstance(doc.get("files"), dict):
        return None
    return doc


def require(folder: Path, recipe: str) -> dict:
    """The stamp's document; MbuildError (rebuild) if there is none or it is not a valid stamp."""
    path = folder / STAMP
    rebuild = f"rebuild it: mbuild build {recipe} --out {folder} --force"
    if not folder.is_dir():
        raise MbuildError(f"output folder not found; run `mbuild build {recipe}` first", file=folder)
    if not path.is_file():
        raise MbuildError(f"no build stamp: the folder was not written by `mbuild build` (or by an older mbuild); "
                          f"{rebuild}", file=path)
    try:
        doc = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, ValueError) as e:
        raise MbuildError(f"the build stamp is not valid JSON ({engine_message(e)}); {rebuild}", file=path) from None
    files = doc.get("files") if isinstance(doc, dict) else None
    if not isinstance(files, dict) or not files:
        raise MbuildError(f"the build stamp lists no files; {rebuild}", file=path, key="files")
    for rel, entry in files.items():
        p = PurePosixPath(rel)
        if (not rel or p.is_absolute() or ".." in p.parts or not isinstance(entry, list) or len(entry) != 2
                or not isinstance(entry[0], int) or isinstance(entry[0], bool) or not isinstance(entry[1], str)):
            raise MbuildError(f"the build stamp's entry is not [size, sha256] of a file in the folder; {rebuild}",
                              file=path, key=f"files.{rel}"[:400])
    return doc
