"""The data root and the sources manifest: every external file is named by its path under the data
root and pinned by its sha256, so a build never silently runs on different inputs."""

from __future__ import annotations

import os
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import yaml

from mbuild.core.errors import MbuildError
from mbuild.core.files import sha256, write_text
from mbuild.inputs.check import data_path, read_yaml, shorten

# What the package carries (importlib.resources finds it in a checkout, an editable install and a
# wheel alike): the paper's tables, Charles et al.'s landmarks and the sources manifest
PACKAGE_DATA = Path(str(resources.files("mbuild").joinpath("data")))
TABLES = PACKAGE_DATA / "tables"
LANDMARKS = PACKAGE_DATA / "landmarks" / "charles_to_mouse.yaml"
MANIFEST = PACKAGE_DATA / "manifest.yaml"
DATA_ENV = "MBUILD_DATA"
CACHE_ENV = "MBUILD_CACHE"
LENGTH_UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}


def _checkout_of(path: Path) -> Path | None:
    """The mbuild checkout (a folder with pyproject.toml and mbuild/__init__.py) holding `path`."""
    for p in [path, *path.parents]:
        if (p / "pyproject.toml").is_file() and (p / "mbuild" / "__init__.py").is_file():
            return p
    return None


# the checkout this package runs from (None when installed from a wheel: then site-packages holds it)
CHECKOUT = _checkout_of(Path(__file__).resolve().parent)
DEFAULT_DATA_ROOT = (CHECKOUT or Path.cwd()).parent / "shared" / "data"  # beside the checkout


def config_file() -> Path:
    """The user's settings: $XDG_CONFIG_HOME/mbuild/config.toml (default ~/.config/mbuild/config.toml)."""
    base = os.environ.get("XDG_CONFIG_HOME") or Path.home() / ".config"
    return Path(base) / "mbuild" / "config.toml"


def config() -> dict:
    """The config file's settings (`data = "..."`, `cache = "..."`; relative paths are relative to
    the file's folder), {} if there is none. A file that is not TOML is a clean error naming it."""
    path = config_file()
    if not path.is_file():
        return {}
    try:
        doc = tomllib.loads(path.read_text())
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as e:
        raise MbuildError(f"the config file cannot be read as TOML: {e}", file=path) from None
    for key in ("data", "cache"):
        if key in doc and not (isinstance(doc[key], str) and doc[key].strip()):
            raise MbuildError("expected a folder path (a string)", file=path, key=key)
    return {k: (path.parent / doc[k]) for k in ("data", "cache") if k in doc}


def data_candidates(option=None, near: str | os.PathLike | None = None) -> list[tuple[Path, str]]:
    """Where the data root may be, in order: --data, $MBUILD_DATA, the config file, ../shared/data
    beside the checkout this package runs from, ../shared/data beside the checkout holding `near`
    (the recipe). The first one set wins; the checkouts' folders are only tried when nothing is set."""
    if option:
        return [(Path(option), "--data")]
    if os.environ.get(DATA_ENV):
        return [(Path(os.environ[DATA_ENV]), f"${DATA_ENV}")]
    if "data" in config():
        return [(config()["data"], f"`data` in {config_file()}")]
    out = []
    if CHECKOUT:
        out.append((CHECKOUT.parent / "shared" / "data", "../shared/data beside the mbuild checkout"))
    clone = _checkout_of(Path(near).resolve().parent) if near else None
    if clone and clone != CHECKOUT:
        out.append((clone.parent / "shared" / "data", "../shared/data beside the recipe's checkout"))
    return out


def data_root(option: str | os.PathLike | None = None, near: str | os.PathLike | None = None) -> Path:
    """The data root (see `data_candidates` for the order); MbuildError naming where it looked."""
    tried = data_candidates(option, near)
    for root, _ in tried:
        if root.is_dir():
            return root.resolve()
    where = "; ".join(f"{root} ({how})" for root, how in tried) or "nowhere: no --data, no $MBUILD_DATA, " \
        f"no {config_file()} and no checkout"
    raise MbuildError(
        f"data root not found (looked in {where}); point --data or ${DATA_ENV} at the folder that holds "
        f"farms-mouse/ and charles-hindlimb/, or write `data = \"/path/to/data\"` into {config_file()}",
        file=tried[0][0] if tried else config_file(),
    )


def cache_folder() -> Path:
    """Where stage results are cached: $MBUILD_CACHE, else `cache` in the config file, else
    $XDG_CACHE_HOME/mbuild/stages (default ~/.cache/mbuild/stages): never inside the package."""
    if os.environ.get(CACHE_ENV):
        return Path(os.environ[CACHE_ENV])
    if "cache" in config():
        return config()["cache"]
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "mbuild" / "stages"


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


MANIFEST_HEADER = ("# External inputs of mbuild, as paths under the data root (../shared/data by default,\n"
                   "# --data or $MBUILD_DATA to override) with their sha256. See ../shared/data/README.md.\n")


def write_manifest(path: Path, root: Path, keys: list[str], units: dict[str, str]) -> None:
    """Pin the given files under the data root (used once, by `mbuild sources lock`)."""
    files = {}
    for key in sorted(keys):
        entry = {"sha256": sha256(root / key)}
        if key in units:
            entry["units"] = units[key]
        files[key] = entry
    text = (
        MANIFEST_HEADER
        + yaml.safe_dump({"files": files}, sort_keys=True)
    )

    write_text(path, text)
