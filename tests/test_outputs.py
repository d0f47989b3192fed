"""Outputs as one set: a failed or killed build never leaves a mixed folder, "up to date" is checked
against every output file, builds into one folder take turns, the stage cache heals, and anything
unforeseen is one line and exit code 3."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import yaml

from conftest import REPO, tiny_recipe


def env(**extra) -> dict:
    e = {**os.environ, "PYTHONUNBUFFERED": "1", **extra}
    return {k: v for k, v in e.items() if v is not None}


def cmd(recipe, out, data, *more) -> list[str]:
    return [sys.executable, "-m", "mbuild.cli", "build", str(recipe), "--data", str(data), "--out", str(out),
            "--poses", "3", *map(str, more)]


def build(recipe, out, data, *more, **extra_env):
    return subprocess.run(cmd(recipe, out, data, *more), capture_output=True, text=True, env=env(**extra_env))


def snapshot(folder: Path) -> dict:
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def litter(out: Path) -> list[Path]:
    return sorted(out.parent.glob(f".{out.name}.staging-*")) + sorted(out.parent.glob(f".{out.name}.old-*"))


def complete(out: Path) -> bool:
    """The folder is one whole build: its stamp lists every file, each with its size and sha256."""
    from mbuild.core import files as atomic

    stamp = json.loads((out / ".mbuild-stamp").read_text())
    return stamp["passed"] and atomic.matches(out, stamp["files"]) and (out / "arm.urdf").is_file()


def failing(recipe: Path) -> Path:
    """The same arm, now compared with the paper: 4 bones != 108 is a FAIL line (exit code 1)."""
    doc = yaml.safe_load(recipe.read_text())
    doc["validate"] = {"paper": True}
    recipe.write_text(yaml.safe_dump(doc, sort_keys=False))
    return recipe


def nudge(recipe: Path) -> Path:
    """A change to the inputs that still validates: the next build is a real rebuild."""
    doc = yaml.safe_load(recipe.read_text())
    doc["inertia"]["density"] = doc["inertia"].get("density", 1000.0) + 1.0
    recipe.write_text(yaml.safe_dump(doc, sort_keys=False))
    return recipe


def built_with_user_file(arm, out, data, name: str, text: str) -> dict:
    """A good build of `arm` into `out` plus a file of the user's in `out/analysis`; its snapshot."""
    assert build(arm, out, data).returncode == 0
    (out / "analysis").mkdir()
    (out / "analysis" / name).write_text(text)
    return snapshot(out)


def test_failed_validation_keeps_previous_outputs(arm, arm_data, tmp_path):
    out = tmp_path / "out"
    before = built_with_user_file(arm, out, arm_data, "notes.csv", "mine\n")
    failing(arm)
    res = build(arm, out, arm_data)
    assert res.returncode == 1, res.stdout + res.stderr
    assert "FAIL" in res.stdout and "built " not in res.stdout
    assert f"would have gone to {out}/" in res.stdout
    assert snapshot(out) == before
    assert not litter(out)
    # not "up to date" next time: it fails again, still leaving the old outputs
    again = build(arm, out, arm_data)
    assert again.returncode == 1 and "up to date" not in again.stdout
    assert snapshot(out) == before


def test_keep_failed_writes_the_failed_build_elsewhere(arm, arm_data, tmp_path):
    out, kept = tmp_path / "out", tmp_path / "failed"
    assert build(arm, out, arm_data).returncode == 0
    before = snapshot(out)
    failing(arm)
    res = build(arm, out, arm_data, "--keep-failed", kept)
    assert res.returncode == 1, res.stdout + res.stderr
    assert snapshot(out) == before
    assert (kept / "arm.urdf").is_file() and "FAIL" in (kept / "report" / "validation.md").read_text()
    # into the output folder itself when asked; still never "up to date" afterwards
    res = build(arm, out, arm_data, "--keep-failed", out)
    assert res.returncode == 1
    assert snapshot(out) != before and json.loads((out / ".mbuild-stamp").read_text())["passed"] is False
    assert "up to date" not in build(arm, out, arm_data).stdout


@pytest.mark.parametrize("change", ["delete", "modify", "stamp"])
def test_changed_output_means_rebuild(arm, arm_data, tmp_path, change):
    out = tmp_path / "out"
    assert build(arm, out, arm_data).returncode == 0
    assert "up to date" in build(arm, out, arm_data).stdout
    victim = out / "meshes" / "Lower.stl"
    if change == "delete":
        victim.unlink()
    elif change == "modify":
        victim.write_bytes(victim.read_bytes()[:-1] + b"\x01")
    else:
        (out / ".mbuild-stamp").write_text("not a stamp\n")
    res = build(arm, out, arm_data)
    assert res.returncode == 0 and "up to date" not in res.stdout and f"built {out}/" in res.stdout
    assert complete(out)


def test_extra_files_are_carried_over(arm, arm_data, tmp_path):
    out = tmp_path / "out"
    assert build(arm, out, arm_data).returncode == 0
    (out / "analysis" / "moment_arms").mkdir(parents=True)
    (out / "analysis" / "moment_arms" / "a.csv").write_text("x\n")
    res = build(nudge(arm), out, arm_data)
    assert f"built {out}/" in res.stdout
    assert (out / "analysis" / "moment_arms" / "a.csv").read_text() == "x\n"
    assert complete(out) and not litter(out)


def _start(recipe, out, data, **extra_env) -> subprocess.Popen:
    return subprocess.Popen(cmd(recipe, out, data), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=env(**extra_env))


def _wait_for(stream, needle: str, timeout: float = 60.0) -> None:
    found = threading.Event()

    def reader():
        for line in stream:
            if needle in line:
                found.set()
                return

    threading.Thread(target=reader, daemon=True).start()
    assert found.wait(timeout), f"never saw {needle!r}"


@pytest.mark.parametrize("moment", ["export", "before-swap", "mid-swap", "after-swap"])
def test_kill_leaves_old_or_new(arm, arm_data, tmp_path, moment):
    out = tmp_path / "out"
    before = built_with_user_file(arm, out, arm_data, "keep.txt", "keep\n")
    nudge(arm)
    extra = {"MBUILD_TEST_NO_EXCHANGE": "1"} if moment == "mid-swap" else {}
    if moment == "export":
        p = _start(arm, out, arm_data, **extra)
        _wait_for(p.stdout, "export: URDF")
    else:
        p = _start(arm, out, arm_data, MBUILD_TEST_PAUSE=f"{moment}=30", **extra)
        _wait_for(p.stderr, f"test-pause: {moment}")
    p.send_signal(signal.SIGKILL)
    p.wait()
    if moment == "after-swap":
        assert complete(out) and (out / "analysis" / "keep.txt").is_file()
    elif moment == "mid-swap":
        assert not out.exists() and len(list(out.parent.glob(f".{out.name}.old-*"))) == 1
    elif moment == "export":  # killed while validating; had it got further, it is the new one
        assert snapshot(out) == before or complete(out)
    else:
        assert snapshot(out) == before
    if moment != "export":
        assert litter(out)
    res = build(arm, out, arm_data)
    assert res.returncode == 0, res.stdout + res.stderr
    assert not litter(out), litter(out)
    assert complete(out) and (out / "analysis" / "keep.txt").read_text() == "keep\n"


def test_concurrent_builds_take_turns(arm, arm_data, tmp_path):
    out = tmp_path / "out"
    release = tmp_path / "release"
    assert build(arm, out, arm_data).returncode == 0
    nudge(arm)  # so that the next build swaps a new folder in (and pauses there)
    # the first build holds the lock, paused before its swap, until the second is seen waiting for it
    first = _start(arm, out, arm_data, MBUILD_TEST_PAUSE=f"before-swap=120:{release}")
    _wait_for(first.stderr, "test-pause: before-swap")
    second = _start(arm, out, arm_data)
    _wait_for(second.stdout, "waiting for it")
    release.touch()
    o1, _ = first.communicate(timeout=120)
    o2, _ = second.communicate(timeout=120)
    assert first.returncode == 0 and second.returncode == 0, o1 + o2
    assert f"built {out}/" in o1 and "up to date" in o2 and "built " not in o2
    assert complete(out) and not litter(out)


def test_unwritable_output_is_a_clean_error(arm, arm_data, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    for out in (blocker / "out", blocker):
        res = build(arm, out, arm_data)
        assert res.returncode == 2, res.stdout + res.stderr
        assert "Traceback" not in res.stderr and str(blocker) in res.stderr


@pytest.mark.skipif(os.geteuid() == 0, reason="root ignores file permissions")
def test_read_only_output_is_a_clean_error(arm, arm_data, tmp_path):
    out = tmp_path / "ro" / "out"
    assert build(arm, out, arm_data).returncode == 0
    for folder in (out, out.parent):
        folder.chmod(0o555)
        try:
            res = build(nudge(arm), out, arm_data)
        finally:
            folder.chmod(0o755)
        assert res.returncode == 2 and "read-only" in res.stderr and "Traceback" not in res.stderr


@pytest.mark.parametrize("damage", ["empty", "truncated", "garbage", "checksum", "unreadable"])
def test_corrupt_cache_entry_is_recomputed(tmp_path, monkeypatch, capsys, damage):
    from mbuild.inputs import cache

    monkeypatch.setenv("MBUILD_CACHE", str(tmp_path / "cache"))
    cache.store("stage", "k1", {"value": [1, 2, 3]})
    assert cache.load("stage", "k1") == {"value": [1, 2, 3]}
    entry = tmp_path / "cache" / "stage-k1.json"
    text = entry.read_text()
    if damage == "empty":
        entry.write_text("")
    elif damage == "truncated":
        entry.write_text(text[: len(text) // 2])
    elif damage == "garbage":
        entry.write_bytes(b"\xff\xfe\x00junk")
    elif damage == "checksum":
        entry.write_text(text.replace("3", "4"))
    else:
        entry.unlink()
        entry.mkdir()  # a folder where the entry should be cannot be read
    assert cache.load("stage", "k1") is None
    assert cache.load("stage", "k1") is None
    err = capsys.readouterr().err
    assert err.count("warning:") == 1 and str(entry) in err and "recomputing" in err
    if entry.is_dir():
        entry.rmdir()
    cache.store("stage", "k1", {"value": [1, 2, 3]})  # recomputed and stored atomically
    assert cache.load("stage", "k1") == {"value": [1, 2, 3]}
    assert [p.name for p in entry.parent.iterdir()] == ["stage-k1.json"]


def test_cache_that_is_a_file_is_a_clean_error(tmp_path, monkeypatch):
    from mbuild.inputs import cache
    from mbuild.core.errors import MbuildError

    blocker = tmp_path / "cache"
    blocker.write_text("x")
    monkeypatch.setenv("MBUILD_CACHE", str(blocker / "sub"))
    with pytest.raises(MbuildError, match="MBUILD_CACHE") as e:
        cache.load("stage", "k1")
    assert e.value.file == str(blocker)


def test_cache_that_is_a_file_stops_the_build(tmp_path, data_root):
    """The real recipe's muscle stages look in the cache first: exit 2 before any of their work."""
    blocker = tmp_path / "cache"
    blocker.write_text("x")
    t = time.time()
    res = subprocess.run([sys.executable, "-m", "mbuild.cli", "build", "recipes/mouse.yaml", "--data", str(data_root),
                          "--out", str(tmp_path / "out")], capture_output=True, text=True, cwd=REPO,
                         env=env(MBUILD_CACHE=str(blocker)))
    assert res.returncode == 2, res.stdout + res.stderr
    assert "Traceback" not in res.stderr and str(blocker) in res.stderr and "MBUILD_CACHE" in res.stderr
    assert time.time() - t < 30
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("where", ["cli", "before-carry-over"])
def test_internal_error_is_one_line_and_exit_3(arm, arm_data, tmp_path, where):
    out = tmp_path / "out"
    assert build(arm, out, arm_data).returncode == 0
    before = snapshot(out)
    res = build(nudge(arm), out, arm_data, MBUILD_TEST_INTERNAL_ERROR=where, XDG_CACHE_HOME=str(tmp_path / "xdg"))
    assert res.returncode == 3, res.stdout + res.stderr
    log = tmp_path / "xdg" / "mbuild" / "last-error.log"
    lines = res.stderr.strip().splitlines()
    assert lines[-1] == (f"error: internal error: RuntimeError: test hook: unforeseen failure"
                         f"{' at before-carry-over' if where != 'cli' else ''} \u2014 please report it; "
                         f"the traceback is in {log}")
    assert "Traceback" not in res.stderr and "Traceback" in log.read_text()
    assert snapshot(out) == before and not litter(out)
