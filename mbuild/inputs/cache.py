"""Content-addressed cache of stage results (JSON under $MBUILD_CACHE, else the
config file's `cache`, else ~/.cache/mbuild/stages: see `sources.cache_folder`): a stage's
output is reused when nothing it depends on (its settings, the sources' checksums, the skeleton,
its code) changed. Deleting the folder is always safe.

The cache heals: an entry that is empty, truncated, corrupt (it carries the sha256 of its content),
without schema and checksum or unreadable is reported once on stderr, ignored and recomputed. Entries are written atomically.
A cache folder that cannot be used is an MbuildError naming it (`check`, run by the first
look-up, before a stage's expensive work)."""

from __future__ import annotations

import hashlib
import json
import os
import sys
import tempfile
from pathlib import Path

from mbuild.core.files import write_text
from mbuild.core.errors import MbuildError
from mbuild.inputs.sources import cache_folder

PACKAGE = Path(__file__).resolve().parents[1]  # the mbuild package
SCHEMA = "mbuild-cache/1"
_warned: set[str] = set()
_checked: set[str] = set()


def key(*parts, code: tuple[str, ...] = ()) -> str:
    h = hashlib.sha256()
    for p in parts:
        h.update(json.dumps(p, sort_keys=True, default=str).encode())
    for src in code:
        h.update((PACKAGE / src).read_bytes())
    return h.hexdigest()[:20]


def folder() -> Path:
    return cache_folder()


def _unusable(path: Path, why: str) -> MbuildError:
    return MbuildError(f"the stage cache cannot be used: {why}; set MBUILD_CACHE to a writable folder "
                       "(or remove what is in the way)", file=path)


def check() -> Path:
    """The cache folder, created if need be; MbuildError if it is not a writable folder."""
    path = folder()
    for p in [path, *path.parents]:
        if p.exists() or p == Path(p.anchor):
            if not p.is_dir():
                raise _unusable(p, "this is a file, not a folder")
            break
    try:
        path.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".probe-", dir=path)
        os.close(fd)
        os.unlink(probe)
    except OSError as e:
        raise _unusable(path, e.strerror or str(e)) from e
    return path


def _digest(doc) -> str:
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()


def _warn(path: Path, why: str) -> None:
    if str(path) not in _warned:
        _warned.add(str(path))
        print(f"warning: {path}: cache entry {why}; ignoring it and recomputing", file=sys.stderr, flush=True)


def load(stage: str, k: str):
    """The cached result of `stage` under key `k`, or None (missing, or unusable: then warned once)."""
    base = folder()
    if str(base) not in _checked:  # before the stage's expensive work, on its first look-up
        check()
        _checked.add(str(base))
    path = base / f"{stage}-{k}.json"
    if not path.exists():
        return None
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as e:
        _warn(path, f"is unreadable ({getattr(e, 'strerror', None) or e})")
        return None
    if not text.strip():
        _warn(path, "is empty")
        return None
    try:
        doc = json.loads(text)
    except ValueError:
        _warn(path, "is truncated or corrupt (not valid JSON)")
        return None
    if isinstance(doc, dict) and doc.get("schema") == SCHEMA:
        if doc.get("key") != k or doc.get("sha256") != _digest(doc.get("doc")):
            _warn(path, "is corrupt (its checksum does not match)")
            return None
        return doc["doc"]
    if isinstance(doc, (list, dict)) and doc:  # an older mbuild's, or edited by hand: nothing vouches for it
        _warn(path, "has no schema or checksum (an older mbuild's, or edited)")
        return None
    _warn(path, "is not a cache entry")
    return None


def store(stage: str, k: str, doc) -> None:
    """Write the entry atomically. A failure to write is a warning: the result in hand is good."""
    path = folder() / f"{stage}-{k}.json"
    entry = {"schema": SCHEMA, "key": k, "sha256": _digest(doc), "doc": doc}
    try:
        write_text(path, json.dumps(entry, indent=1) + "\n")
    except OSError as e:
        print(f"warning: {path}: could not write the cache entry ({e.strerror or e}); "
              "the stage will be recomputed next time", file=sys.stderr, flush=True)
