"""Content-addressed cache of stage results (JSON under build/.cache/, or $MBUILD_CACHE): a stage's
output is reused when nothing it depends on (its settings, the sources' checksums, the skeleton,
its code) changed. Deleting the folder is always safe."""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

from .atomic import write_text
from .sources import REPO_ROOT

PACKAGE = Path(__file__).resolve().parent


def key(*parts, code: tuple[str, ...] = ()) -> str:
    h = hashlib.sha256()
    for p in parts:
        h.update(json.dumps(p, sort_keys=True, default=str).encode())
    for src in code:
        h.update((PACKAGE / src).read_bytes())
    return h.hexdigest()[:20]


def folder() -> Path:
    return Path(os.environ.get("MBUILD_CACHE") or REPO_ROOT / "build" / ".cache")


def load(stage: str, k: str):
    path = folder() / f"{stage}-{k}.json"
    return json.loads(path.read_text()) if path.is_file() else None


def store(stage: str, k: str, doc) -> None:
    write_text(folder() / f"{stage}-{k}.json", json.dumps(doc, indent=1) + "\n")
