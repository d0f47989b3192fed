"""Writes that never leave a half-written file: write beside the target, then rename over it; and
an output folder replaced as one set (swap_in), with its lock and the litter of killed builds."""

from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path


def write_bytes(path: Path, data: bytes) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_text(path: Path, text: str) -> None:
    write_bytes(path, text.encode("utf-8"))


# --- one output folder replaced as a whole -------------------------------------------------------
#
# A build writes everything (its stamp included) into `.NAME.staging-<pid>-*` beside the output
# folder NAME, then swaps the two folders: with renameat2(RENAME_EXCHANGE) where the kernel offers it
# (one atomic step), else by renaming NAME to `.NAME.old-<pid>` and the staging folder to NAME. The
# old folder is deleted afterwards. A kill at any moment leaves the complete old or the complete new
# folder at NAME, or (fallback only, between the two renames) no NAME and a complete `.NAME.old-*`,
# which `clean_litter` puts back. `.NAME.lock` beside it serialises builds into NAME.

import ctypes
import errno
import fcntl
import shutil
import sys
import time
from contextlib import contextmanager
from mbuild.core.errors import MbuildError

_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def test_pause(point: str) -> None:
    """Test hook only: MBUILD_TEST_PAUSE=POINT=SECONDS[:FILE] sleeps at POINT (announced on stderr),
    for SECONDS or until FILE exists, whichever comes first."""
    spec = os.environ.get("MBUILD_TEST_PAUSE", "")
    name, _, rest = spec.partition("=")
    if name == point:
        seconds, _, until = rest.partition(":")
        print(f"test-pause: {point}", file=sys.stderr, flush=True)
        deadline = time.monotonic() + float(seconds or 5)
        while time.monotonic() < deadline and not (until and os.path.exists(until)):
            time.sleep(0.02)


def _exchange(a: Path, b: Path) -> bool:
    """Swap the names a and b atomically; False if the platform cannot (then nothing happened)."""
    if os.environ.get("MBUILD_TEST_NO_EXCHANGE") or not sys.platform.startswith("linux"):
        return False
    try:
        fn = ctypes.CDLL(None, use_errno=True).renameat2
    except (OSError, AttributeError):
        return False
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    if fn(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.EINVAL, errno.ENOSYS, errno.ENOTSUP, errno.EOPNOTSUPP):
        return False
    raise OSError(err, os.strerror(err), str(b))


def old_name(out: Path) -> Path:
    return out.parent / f".{out.name}.old-{os.getpid()}"


def swap_in(staging: Path, out: Path) -> None:
    """Make the complete folder `staging` the folder `out`, replacing any old one as a whole."""
    if not out.exists():
        os.rename(staging, out)
        return
    test_pause("before-swap")
    if _exchange(staging, out):
        # the staging name now holds the old folder, which is litter under that name
        test_pause("after-swap")
        shutil.rmtree(staging, ignore_errors=True)
        return
    old = old_name(out)
    os.rename(out, old)
    try:
        test_pause("mid-swap")
        os.rename(staging, out)
    except BaseException:
        os.rename(old, out)
        raise
    # a `.NAME.old-*` is restored by the next build if NAME is missing: rename it to a name that
    # is only ever deleted before deleting it (which may be cut short)
    trash = out.parent / f".{out.name}.staging-{os.getpid()}-old"
    os.rename(old, trash)
    test_pause("after-swap")
    shutil.rmtree(trash, ignore_errors=True)


def litter(out: Path) -> list[Path]:
    return sorted(out.parent.glob(f".{out.name}.staging-*")) + sorted(out.parent.glob(f".{out.name}.old-*"))


def clean_litter(out: Path, log=None) -> None:
    """Remove what killed builds left beside `out` (call with the lock held: then nothing is live).
    If a kill fell between the two renames of the fallback swap, put the old folder back first."""
    olds = sorted(out.parent.glob(f".{out.name}.old-*"), key=lambda p: p.stat().st_mtime)
    if not out.exists() and olds:
        os.rename(olds[-1], out)
        if log:
            log(f"{out}: restored the previous outputs from {olds[-1].name} (an interrupted build)")
    for p in litter(out):
        if p.is_dir() and not p.is_symlink():
            shutil.rmtree(p, ignore_errors=True)
        else:
            p.unlink(missing_ok=True)
        if log:
            log(f"{out}: removed {p.name}, left by an interrupted build")


@contextmanager
def locked(out: Path, log=None):
    """Hold `.NAME.lock` beside `out` for the block; a second build into `out` waits for the first."""
    path = out.parent / f".{out.name}.lock"
    try:
        f = open(path, "a")
    except OSError as e:
        raise MbuildError(f"cannot create the build lock: {e.strerror}", file=path) from e
    with f:
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            if log:
                log(f"{out}: another build into this folder is running; waiting for it (lock {path})")
            fcntl.flock(f, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


def sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


file_sha256 = sha256


def manifest(folder: Path, skip: tuple[str, ...] = ()) -> dict[str, list]:
    """{relative path: [size, sha256]} of every file under `folder` (POSIX paths, sorted)."""
    files = {}
    for p in sorted(folder.rglob("*")):
        rel = p.relative_to(folder).as_posix()
        if p.is_file() and rel not in skip:
            files[rel] = [p.stat().st_size, file_sha256(p)]
    return files


def matches(folder: Path, files: dict[str, list]) -> bool:
    """True if every file of the manifest is under `folder` with its size and sha256."""
    for rel, (size, digest) in files.items():
        p = folder / rel
        try:
            if not p.is_file() or p.stat().st_size != size or file_sha256(p) != digest:
                return False
        except OSError:
            return False
    return True


def _link_or_copy(src, dst):
    try:
        os.link(src, dst)
    except OSError:
        shutil.copy2(src, dst)


def carry_over(old: Path, new: Path, names: list[str]) -> None:
    """Hard-link (else copy) the top-level entries `names` of `old` into `new`; `old` is left intact."""
    for name in names:
        src, dst = old / name, new / name
        if src.is_symlink():
            os.symlink(os.readlink(src), dst)
        elif src.is_dir():
            shutil.copytree(src, dst, symlinks=True, copy_function=_link_or_copy)
        elif src.is_file():
            _link_or_copy(src, dst)
