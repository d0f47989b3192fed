"""Content-addressed cache of stage results (JSON under build/.cache/): a stage's output is reused
when nothing it depends on — its settings, the sources' checksums, the skeleton, its code — changed."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

from .atomic import write_text
from .sources import REPO_ROOT

CACHE = REPO_ROOT / "build" / ".cache"
PACKAGE = Path(__file__).resolve().parent


def key(*parts, code: tuple[str, ...] = ()) -> str:
    h = hashlib.sha256()
    for p in parts:
        h.update(json.dumps(p, sort_keys=True, default=str).encode())
    for src in code:
        h.update((PACKAGE / src).read_bytes())
    return h.hexdigest()[:20]


def load(stage: str, k: str):
    path = CACHE / f"{stage}-{k}.json"
    return json.loads(path.read_text()) if path.is_file() else None


def store(stage: str, k: str, doc) -> None:
    write_text(CACHE / f"{stage}-{k}.json", json.dumps(doc, indent=1) + "\n")
