"""The data root and the sources manifest: every external file is named by its path under the data
root and pinned by its sha256, so a build never silently runs on different inputs."""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass
from pathlib import Path

import yaml

from mbuild.core.errors import MbuildError
from mbuild.core.files import sha256, write_text
from mbuild.inputs.check import data_path, read_yaml, shorten

REPO_ROOT = Path(__file__).resolve().parents[2]
DEFAULT_DATA_ROOT = REPO_ROOT.parent / "shared" / "data"
DATA_ENV = "MBUILD_DATA"
LENGTH_UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}


def data_root(option: str | os.PathLike | None = None) -> Path:
    """The data root: the --data option, else $MBUILD_DATA, else ../shared/data beside the repository."""
    if option:
        root, how = Path(option), "--data"
    elif os.environ.get(DATA_ENV):
        root, how = Path(os.environ[DATA_ENV]), f"${DATA_ENV}"
    else:
        root, how = DEFAULT_DATA_ROOT, "the default data root"
    if not root.is_dir():
        raise MbuildError(
            f"data root not found (set by {how}); point --data or ${DATA_ENV} at the folder "
            "that holds farms-mouse/ and charles-hindlimb/",
            file=root,
        )
    return root.resolve()


@dataclass(frozen=True)
class Source:
    key: str  # path under the data root, forward slashes
    sha256: str
    units: str | None  # length unit of a mesh source

    @property
    def scale(self) -> float:
        return LENGTH_UNITS[self.units or "m"]


class Manifest:
    """sources/manifest.yaml: `files: {relative/path: {sha256: ..., units: m}}`."""

    def __init__(self, path: Path, root: Path, referrer: str | None = None):

        self.path = Path(path)
        self.root = root
        if referrer and self.path.is_dir():
            raise MbuildError(f"sources manifest is a directory, not a file: {self.path}", file=referrer,
                              key="sources")
        if referrer and not self.path.exists():
            raise MbuildError(f"sources manifest not found: {self.path}", file=referrer, key="sources")
        doc = read_yaml(self.path, "sources manifest")
        if not isinstance(doc, dict) or not isinstance(doc.get("files"), dict):
            raise MbuildError("expected a mapping with a 'files' mapping", file=self.path, key="files")
        self.sources: dict[str, Source] = {}
        for key, entry in doc["files"].items():
            if not isinstance(key, str):
                raise MbuildError(f"expected a path under the data root, got {shorten(key, 80)}", file=self.path,
                                  key="files")
            data_path(key, root, str(self.path), f"files.{shorten(key, 200)}")
            if not isinstance(entry, dict) or not isinstance(entry.get("sha256"), str):
                raise MbuildError("expected {sha256: <hex>, units: ...}", file=self.path, key=f"files.{key}")
            units = entry.get("units")
            if units is not None and units not in LENGTH_UNITS:
                raise MbuildError(
                    f"unknown length unit {units!r}; expected one of {sorted(LENGTH_UNITS)}",
                    file=self.path, key=f"files.{key}.units",
                )
            self.sources[key] = Source(key, entry["sha256"], units)
        self._verified: set[str] = set()

    @property
    def verified(self) -> set[str]:
        """The sources whose existence and checksum have been verified so far."""
        return set(self._verified)

    def get(self, key: str, referrer: str | None = None, ref_key: str | None = None) -> Source:
        if key not in self.sources:
            raise MbuildError(
                f"{key!r} is not listed in the sources manifest {self.path}", file=referrer, key=ref_key
            )
        return self.sources[key]

    def resolve(self, key: str, referrer: str | None = None, ref_key: str | None = None) -> Path:
        """Absolute path of a listed source, after checking that it exists and is unchanged."""
        src = self.get(key, referrer, ref_key)
        path = self.root / key
        if key in self._verified:
            return path

        data_path(key, self.root, str(self.path), f"files.{key}")
        if path.is_dir():
            raise MbuildError(f"source is a directory, not a file (listed in {self.path})", file=path)
        if not path.is_file():
            raise MbuildError(
                f"source file missing under the data root {self.root} (listed in {self.path})", file=path
            )
        try:
            digest = sha256(path)
        except PermissionError:
            raise MbuildError("source file is not readable (permission denied)", file=path) from None
        except OSError as e:
            raise MbuildError(f"source file cannot be read: {e.strerror or e}", file=path) from None
        if digest != src.sha256:
            raise MbuildError(
                f"source file altered or corrupt: sha256 {digest}, manifest {self.path} expects {src.sha256}",
                file=path,
            )
        self._verified.add(key)
        return path


def write_manifest(path: Path, root: Path, keys: list[str], units: dict[str, str]) -> None:
    """Pin the given files under the data root (used once, by `mbuild sources lock`)."""
    files = {}
    for key in sorted(keys):
        entry = {"sha256": sha256(root / key)}
        if key in units:
            entry["units"] = units[key]
        files[key] = entry
    text = (
        "# External inputs of mbuild, as paths under the data root (../shared/data by default,\n"
        "# --data or $MBUILD_DATA to override) with their sha256. See ../shared/data/README.md.\n"
        + yaml.safe_dump({"files": files}, sort_keys=True)
    )

    write_text(path, text)
