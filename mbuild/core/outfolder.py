"""The output contract of every command that writes (build, convert, import, analyse, simulate
--json/--frames, sources lock): what it may write into, and what it must leave alone.

A folder is written only if it is absent, empty, or carries mbuild's stamp (`.mbuild-stamp`);
anything else is refused (exit 2) unless --force-into, and even then no file that no mbuild command
wrote is deleted or overwritten: a name clash is refused. A command never writes onto its own
inputs (the folder may not be, hold or lie inside an input folder), never into `/`, the data root
or the repository root, and never through a symbolic link (whose target is elsewhere).

The stamp lists in `files` what the command that made the folder wrote, and in `others` what other
mbuild commands wrote into it since (analyse's figures, report/index.html, the renders): a rebuild
carries those over, and marks them stale (`stale`, and a STALE.md note) when the model changed.
A single-file output (`import osim --out`, `sources lock --manifest`, `simulate --json`) replaces
only a file that is recognisably mbuild's and never one of the command's inputs."""

from __future__ import annotations

import errno
import json
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path, PurePosixPath

from mbuild.core.errors import MbuildError
from mbuild.core.files import file_sha256, manifest, write_text
from mbuild.core.stamp import STAMP, STAMP_SCHEMA

NOT_OURS = "not an mbuild output folder; choose an empty one or pass --force-into"
STALE_NOTE = "STALE.md"
REPO_ROOT = Path(__file__).resolve().parents[2]


def _default_roots() -> list[Path]:
    """The repository and the data roots a command may be pointed at without saying so (the same
    defaults as mbuild.inputs.sources, which sits a floor above)."""
    roots = [REPO_ROOT, REPO_ROOT.parent / "shared" / "data"]
    if os.environ.get("MBUILD_DATA"):
        roots.append(Path(os.environ["MBUILD_DATA"]))
    return roots


def _real(p) -> Path:
    try:
        return Path(os.path.realpath(os.path.abspath(p)))
    except (OSError, ValueError):
        return Path(os.path.abspath(p))


def _inside(a: Path, b: Path) -> bool:
    """a is b or lies under b (both resolved)."""
    return a == b or b in a.parents


def stamp_doc(folder: Path) -> dict | None:
    """The stamp in `folder` if it is one of mbuild's (any format version), else None."""
    p = Path(folder) / STAMP
    try:
        if p.is_symlink() or not p.is_file():
            return None
        doc = json.loads(p.read_text())
    except (OSError, UnicodeDecodeError, ValueError):
        return None
    if isinstance(doc, dict) and str(doc.get("schema", "")).startswith("mbuild-stamp"):
        return doc
    return None


def _listed(doc: dict | None, section: str) -> dict:
    d = (doc or {}).get(section)
    if not isinstance(d, dict):
        return {}
    out = {}
    for rel, entry in d.items():
        p = PurePosixPath(str(rel))
        if rel and not p.is_absolute() and ".." not in p.parts and isinstance(entry, list) and len(entry) >= 2:
            out[str(rel)] = entry
    return out


def _check_place(out: Path, option: str, inputs, protect) -> Path:
    """Refusals that hold whatever the folder holds: a symlink, /, a root, an input."""
    out = Path(out)
    if len(os.fsencode(out.name)) > 255:
        raise MbuildError(f"{option}: the name is longer than the file system allows (255 bytes); choose a "
                          "shorter one", file=str(out)[:300])
    if out.is_symlink():
        raise MbuildError(f"{option}: is a symbolic link (to {os.readlink(out)}); name the folder itself, "
                          "mbuild does not write through links", file=out)
    real = _real(out)
    if real == Path(real.anchor):
        raise MbuildError(f"{option}: refusing to write into the file system's root", file=out)
    if real == _real(Path.home()):
        raise MbuildError(f"{option}: refusing to write into the home folder itself; name a folder in it",
                          file=out)
    for root in [*_default_roots(), *(Path(p) for p in protect if p)]:
        r = _real(root)
        if not r.exists():
            continue
        if real == r or real in r.parents:
            raise MbuildError(f"{option}: refusing to write over {r} (a data or repository root) or a folder "
                              "holding it; name a folder of its own", file=out)
        if r != REPO_ROOT and _inside(real, r):
            raise MbuildError(f"{option}: the folder lies inside the data root {r}, which mbuild only reads; "
                              "write elsewhere", file=out)
    for p in inputs:
        if p is None:
            continue
        r = _real(p)
        if _inside(r, real):
            raise MbuildError(f"{option}: the folder is or holds this command's input {p}; mbuild never writes "
                              "onto its own inputs: choose another folder", file=out)
        if Path(p).is_dir() and _inside(real, r):
            raise MbuildError(f"{option}: the folder lies inside this command's input folder {p}; choose "
                              "another folder", file=out)
    return real


@dataclass
class Claim:
    """A folder a command may write: `stamp` is the old stamp (None for an absent or empty folder
    or one taken with --force-into)."""

    path: Path
    stamp: dict | None
    forced: bool


def claim_folder(out, option: str = "--out", inputs=(), protect=(), force_into: bool = False,
                 command: str | None = None) -> Claim:
    """The folder `out` if this command may write into it, else MbuildError (exit 2) naming it. A
    folder that another kind of command made (a conversion's for a build) is refused too: its files
    are not this command's to replace."""
    out = Path(out)
    _check_place(out, option, inputs, protect)
    if out.exists() and not out.is_dir():
        raise MbuildError(f"{option}: this is a file, not a folder; choose a folder", file=out)
    if not out.exists():
        return Claim(out, None, False)
    try:
        entries = list(os.scandir(out))
    except OSError as e:
        raise MbuildError(f"{option}: the folder cannot be read ({e.strerror}); check its permissions",
                          file=out) from None
    doc = stamp_doc(out)
    if doc is not None:
        maker = str(doc.get("command") or "build")
        if command is not None and maker != command:
            raise MbuildError(f"{option}: the folder holds the outputs of `mbuild {maker}`, not of `mbuild {command}`; "
                              "choose another folder", file=out)
        return Claim(out, doc, False)
    if entries and not force_into:
        if (out / STAMP).exists() or (out / STAMP).is_symlink():
            raise MbuildError(f"{NOT_OURS} (its {STAMP} is damaged or not mbuild's, so mbuild cannot tell its own "
                              "files from yours; if the folder holds only mbuild's outputs, remove it and run again)",
                              file=out)
        raise MbuildError(NOT_OURS, file=out)
    return Claim(out, None, bool(entries))


def probe_writable(folder, option: str = "--out") -> None:
    """Find a read-only or full destination before the work: create and remove a file in the
    nearest existing folder of `folder` (root is let through by permissions, not by EROFS)."""
    folder = Path(os.path.abspath(folder))
    existing = next((p for p in [folder, *folder.parents] if p.exists()), Path(folder.anchor))
    if not existing.is_dir():
        raise MbuildError(f"{option}: cannot write here: this is a file, not a folder", file=existing)
    try:
        fd, probe = tempfile.mkstemp(prefix=".mbuild-probe-", dir=existing)
        os.close(fd)
        os.unlink(probe)
    except OSError as e:
        raise MbuildError(f"{option}: cannot write here ({e.strerror}); {advice(e)}", file=existing) from None


def advice(e: OSError) -> str:
    """What to do about an OSError, in a few words."""
    return {
        errno.ENOSPC: "free some space on that disk or write elsewhere",
        errno.EDQUOT: "free some space (disk quota) or write elsewhere",
        errno.EFBIG: "a file-size limit (ulimit -f) stopped the write; raise it or write elsewhere",
        errno.EACCES: "check its permissions or write elsewhere",
        errno.EPERM: "check its permissions or write elsewhere",
        errno.EROFS: "the file system is read-only; write elsewhere",
        errno.EMFILE: "too many open files (ulimit -n); raise the limit",
        errno.ENFILE: "the system has too many open files; retry later",
        errno.ENAMETOOLONG: "the path is too long; choose a shorter one",
        errno.ENOENT: "the path does not exist",
        errno.ENOTDIR: "a part of the path is a file, not a folder",
        errno.EISDIR: "a folder is in the way of a file",
        errno.ELOOP: "too many symbolic links (or a link where none is allowed)",
        errno.ENOMEM: "out of memory; close other programs or raise ulimit -v",
        errno.EIO: "an input/output error of the disk",
    }.get(e.errno, "check the path")


# --- carrying over what others wrote ----------------------------------------------------------------

def _walk(folder: Path):
    for dirpath, dirnames, filenames in os.walk(folder):
        d = Path(dirpath)
        for n in filenames + [x for x in dirnames if (d / x).is_symlink()]:
            p = d / n
            yield p.relative_to(folder).as_posix(), p


def carry_over(old: Claim, staging: Path, model_changed: bool, legacy_built=()) -> dict:
    """Link (else copy) into `staging` every file of the old folder that the old folder's maker did
    not write (the old stamp's `files`): other commands' (its `others`) and the user's. A clash with
    a file the new run wrote is refused unless the old file was mbuild's. Returns the new stamp's
    `others` and `stale` (what was carried over and describes an older model)."""
    import shutil

    out = old.path
    if not out.is_dir():
        return {"others": {}, "stale": []}
    built = _listed(old.stamp, "files")
    others = _listed(old.stamp, "others")
    stale_before = set((old.stamp or {}).get("stale") or []) if old.stamp else set()
    carried, stale = {}, []
    for rel, p in sorted(_walk(out)):
        if rel == STAMP or rel == STALE_NOTE or rel in built or rel.split("/", 1)[0] in legacy_built:
            continue
        dst = staging / rel
        if dst.exists() or dst.is_symlink():
            if rel in others:  # an older run of another command wrote it; the new outputs win
                continue
            raise MbuildError(f"{rel} in the folder was not written by mbuild, and this command would replace "
                              "it; move it away first", file=p)
        dst.parent.mkdir(parents=True, exist_ok=True)
        if p.is_symlink():
            os.symlink(os.readlink(p), dst)
        else:
            try:
                os.link(p, dst)
            except OSError:
                shutil.copy2(p, dst)
        if rel in others:
            carried[rel] = others[rel]
            if model_changed or rel in stale_before:
                stale.append(rel)
    return {"others": carried, "stale": sorted(stale)}


def model_changed(old_stamp: dict | None, new_files: dict, skip=("report/",)) -> bool:
    """Whether the files a build wrote differ from the old stamp's (the report aside)."""
    old = _listed(old_stamp, "files")
    a = {k: v[1] for k, v in old.items() if not k.startswith(skip)}
    b = {k: v[1] for k, v in new_files.items() if not k.startswith(skip)}
    return a != b


def write_stale_note(folder: Path, stale: list[str], command: str) -> None:
    """STALE.md in the folder: the files that describe an earlier model (removed when none are)."""
    p = Path(folder) / STALE_NOTE
    if not stale:
        if p.is_file() and not p.is_symlink():
            p.unlink()
        return
    write_text(p, "# Stale files\n\nThe model in this folder changed since these files were written; they "
                  f"describe the previous model. Run `{command}` again to refresh them.\n\n"
               + "".join(f"- {rel}\n" for rel in stale))


def register(folder: Path, rels, by: str) -> None:
    """Record in the folder's stamp that `by` (another mbuild command) wrote the files `rels`; they
    stop being stale. The stamp's `files` (what the build wrote) are left as they are."""
    folder = Path(folder)
    doc = stamp_doc(folder)
    if doc is None:
        return
    others = _listed(doc, "others")
    stale = set(doc.get("stale") or [])
    for rel in rels:
        p = folder / rel
        if p.is_file() and not p.is_symlink():
            others[rel] = [p.stat().st_size, file_sha256(p), by]
            stale.discard(rel)
    stale &= set(others)
    doc["others"] = dict(sorted(others.items()))
    doc["stale"] = sorted(stale)
    write_text(folder / STAMP, json.dumps(doc, indent=1) + "\n")
    write_stale_note(folder, doc["stale"], "mbuild analyse all")


def unregistered(folder: Path, rels) -> list[str]:
    """Those of `rels` that exist in the folder but no mbuild command wrote (per its stamp)."""
    doc = stamp_doc(folder)
    known = set(_listed(doc, "files")) | set(_listed(doc, "others"))
    return [r for r in rels if (Path(folder) / r).exists() and r not in known]


# --- single-file outputs ----------------------------------------------------------------------------

def claim_file(path, option: str, ours, inputs=(), protect=()) -> Path:
    """The file `path` if this command may write it: absent, or a regular file that `ours(path)` says
    mbuild wrote, and not one of `inputs`; else MbuildError naming it."""
    path = Path(path)
    if len(os.fsencode(path.name)) > 255:
        raise MbuildError(f"{option}: the name is longer than the file system allows (255 bytes)",
                          file=str(path)[:300])
    if path.is_symlink():
        raise MbuildError(f"{option}: is a symbolic link (to {os.readlink(path)}); name the file itself",
                          file=path)
    real = _real(path)
    for p in inputs:
        if p is not None and (_real(p) == real or (Path(p).is_dir() and _inside(real, _real(p)))):
            raise MbuildError(f"{option}: this is the command's input {p}; mbuild never writes onto its own "
                              "inputs: choose another file", file=path)
    for root in [*_default_roots(), *(Path(q) for q in protect if q)]:
        r = _real(root)
        if r.exists() and r != REPO_ROOT and _inside(real, r):
            raise MbuildError(f"{option}: the file lies inside the data root {r}, which mbuild only reads",
                              file=path)
    if path.exists():
        if path.is_dir():
            raise MbuildError(f"{option}: this is a folder, not a file", file=path)
        if not path.is_file():
            raise MbuildError(f"{option}: not a regular file (a FIFO or device?); choose a file", file=path)
        try:
            mine = ours(path)
        except (OSError, UnicodeDecodeError, ValueError):
            mine = False
        if not mine:
            raise MbuildError(f"{option}: the file exists and was not written by mbuild; choose another name "
                              "(mbuild replaces only its own files)", file=path)
    probe_writable(path.parent, option)
    return path


def head(path: Path, n: int = 4096) -> str:
    with open(path, "rb") as f:
        return f.read(n).decode("utf-8", errors="replace")


def json_with(path: Path, *keys: str) -> bool:
    """A JSON object holding every key: how a JSON output of mbuild is recognised."""
    if Path(path).stat().st_size > 50_000_000:
        return False
    doc = json.loads(Path(path).read_text())
    return isinstance(doc, dict) and all(k in doc for k in keys)


def regular_input(path, what: str = "input", referrer=None, key=None) -> Path:
    """Refuse a FIFO, device, socket or folder given as an input file, before anything opens it
    (open() on a FIFO blocks)."""
    import stat as st

    path = Path(path)
    try:
        s = os.stat(path)
    except FileNotFoundError:
        raise MbuildError(f"file not found (the {what})", file=referrer or path, key=key if referrer else None) from None
    except OSError as e:
        raise MbuildError(f"{what} cannot be read ({e.strerror}); {advice(e)}", file=path) from None
    if st.S_ISDIR(s.st_mode):
        raise MbuildError(f"{what} is a folder, not a file", file=path)
    if not st.S_ISREG(s.st_mode):
        raise MbuildError(f"{what} is not a regular file (a FIFO, device or socket); give a file", file=path)
    return path


# --- commands that write into a part of another command's folder (analyse's subcommands) ---------

def claim_part(target, option: str = "--out", inputs=()) -> tuple[Path, dict[str, tuple]]:
    """`target` may be written if it lies in an mbuild folder (itself or up to two levels up carrying
    a stamp) or is absent or empty. Returns the folder whose stamp records the writes (the nearest
    stamped one, else `target` itself) and a snapshot for `finish_part`."""
    target = Path(target)
    _check_place(target, option, inputs, ())
    if target.exists() and not target.is_dir():
        raise MbuildError(f"{option}: this is a file, not a folder; choose a folder", file=target)
    for owner in [target, *list(target.parents)[:2]]:
        if stamp_doc(owner) is not None:
            return owner, _files(owner)
    claim_folder(target, option, inputs)
    return target, {}


def _files(folder: Path) -> dict[str, tuple]:
    out = {}
    for rel, p in _walk(folder):
        try:
            st = p.lstat()
        except OSError:
            continue
        out[rel] = (st.st_size, st.st_mtime_ns, st.st_ino)
    return out


def finish_part(owner: Path, before: dict[str, tuple], by: str) -> None:
    """Record what was written into `owner` since `before`: in its stamp's `others` if it has one,
    else a stamp of its own (the folder is then mbuild's)."""
    owner = Path(owner)
    now = _files(owner)
    written = sorted(r for r, v in now.items() if before.get(r) != v and r not in (STAMP, STALE_NOTE))
    if stamp_doc(owner) is not None:
        register(owner, written, by)
        return
    doc = {"schema": STAMP_SCHEMA, "command": by, "passed": True, "files": manifest(owner, skip=(STAMP,))}
    write_text(owner / STAMP, json.dumps(doc, indent=1) + "\n")
