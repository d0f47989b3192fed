"""Hostile inputs, faults and careless users (issue 21): no command deletes or overwrites what no
mbuild command wrote, writes onto its inputs, or answers anything but a clean exit 2 naming the
path; permissions are exercised as a real non-root user (a forked child that drops to uid 65534),
limits with setrlimit, kills and Ctrl-C on real subprocesses.

Most cases are `mbuild ...` in-process (cli.main, refusals come before any work) or direct calls
on tiny synthetic inputs; one tiny arm build (module fixture) serves the simulate/analyse cases."""

from __future__ import annotations

import errno
import io
import json
import os
import re
import resource
import shutil
import signal
import stat
import subprocess
import sys
import tempfile
import threading
import time
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import pytest
import yaml

from conftest import REPO, tiny_recipe
from mbuild import cli
from mbuild.core import files as atomic
from mbuild.core import outfolder
from mbuild.core.errors import MbuildError
from mbuild.core.stamp import STAMP
from mbuild.inputs import cache
from mbuild.inputs.sources import sha256

# what a forked child running as uid 65534 needs, imported while it still can (the interpreter's
# own folder is root's)
import mbuild.apps.analyse  # noqa: F401,E402
import mbuild.apps.build  # noqa: F401,E402
import mbuild.apps.convert  # noqa: F401,E402
import mbuild.apps.simulate  # noqa: F401,E402
import mbuild.apps.simulate.mujoco  # noqa: F401,E402
import mbuild.inputs.recipe  # noqa: F401,E402
import mbuild.inputs.conversion  # noqa: F401,E402
import mbuild.stages.pipeline  # noqa: F401,E402
import plistlib  # noqa: F401,E402 (imported late by dependencies of the stages)
import timeit  # noqa: F401,E402
import zoneinfo  # noqa: F401,E402
import traceback  # noqa: F401,E402
import mujoco  # noqa: F401,E402

NOBODY = 65534
PY = sys.executable


# --- helpers -----------------------------------------------------------------------------------------

@pytest.fixture(autouse=True)
def _private_env(tmp_path, monkeypatch):
    monkeypatch.setenv("MBUILD_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    monkeypatch.setenv("MBUILD_JOBS", "1")
    cache._checked.clear()


class Res:
    def __init__(self, code, out, err):
        self.code, self.out, self.err = code, out, err

    @property
    def text(self):
        return self.out + self.err

    def clean(self, code=2, *words):
        """Exit `code`, no traceback, every word in the output."""
        assert self.code == code, (self.code, self.text)
        assert "Traceback" not in self.text and "internal error" not in self.text, self.text
        for w in words:
            assert str(w) in self.text, (w, self.text)
        return self

    def ran(self):
        """A run with a verdict (exit 0 passed, 1 failed), not refused (2) or crashed."""
        assert self.code in (0, 1) and "verdict" in self.text, (self.code, self.text)
        return self.clean(self.code)


def mb(*args) -> Res:
    """`mbuild ARGS` in this process, through cli.main (its error handling included)."""
    out, err = io.StringIO(), io.StringIO()
    code = 0
    with redirect_stdout(out), redirect_stderr(err):
        try:
            cli.main([str(a) for a in args])
        except SystemExit as e:
            code = e.code if isinstance(e.code, int) else 1
    return Res(code, out.getvalue(), err.getvalue())


def as_nobody(*args, env=None) -> Res:
    """`mbuild ARGS` in a forked child that dropped to uid/gid 65534 (a real non-root user); as a
    non-root runner, the child stays who it is."""
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child
        try:
            os.close(r)
            if os.getuid() == 0:
                os.setgroups([])
                os.setgid(NOBODY)
                os.setuid(NOBODY)
            os.environ.update(env or {})
            if callable(args[0]):  # a function: MbuildError is exit 2, as in the CLI
                try:
                    args[0]()
                    res = Res(0, "", "")
                except MbuildError as e:
                    res = Res(2, "", f"error: {e.format()}")
            else:
                res = mb(*args)
            log = Path(os.environ.get("XDG_CACHE_HOME", "/nonexistent")) / "mbuild" / "last-error.log"
            if res.code == 3 and log.is_file():  # show what went wrong
                res.err += log.read_text()[-3000:]
            payload = json.dumps([res.code, res.out, res.err]).encode()
        except BaseException as e:  # noqa: BLE001
            payload = json.dumps([99, "", repr(e)]).encode()
        with os.fdopen(w, "wb") as f:
            f.write(payload)
        os._exit(0)
    os.close(w)
    with os.fdopen(r, "rb") as f:
        data = f.read()
    os.waitpid(pid, 0)
    return Res(*json.loads(data))


def sub(*args, env=None, preexec=None, timeout=60, **kw) -> subprocess.CompletedProcess:
    e = {**os.environ, "PYTHONPATH": str(REPO), **(env or {})}
    return subprocess.run([PY, "-m", "mbuild.cli", *map(str, args)], capture_output=True, text=True, env=e,
                          preexec_fn=preexec, timeout=timeout, cwd=kw.get("cwd", REPO))


def tree(folder: Path) -> dict:
    """Every file under `folder` (links as their target text) with its bytes."""
    out = {}
    for p in sorted(Path(folder).rglob("*")):
        rel = p.relative_to(folder).as_posix()
        if p.is_symlink():
            out[rel] = ("link", os.readlink(p))
        elif p.is_file():
            out[rel] = p.read_bytes()
    return out


@pytest.fixture(scope="module")
def pub():
    """A folder every user may enter (pytest's own are root's, 0700)."""
    base = Path(tempfile.mkdtemp(prefix="mbuild-hostile-"))
    os.chmod(base, 0o755)
    yield base
    shutil.rmtree(base, ignore_errors=True)


@pytest.fixture(scope="module")
def arm_dir(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("arm")
    tiny_recipe(tmp)
    return tmp


@pytest.fixture(scope="module")
def built(tmp_path_factory, arm_dir):
    """The tiny arm, built once (a real build: stamp, report, meshes)."""
    out = arm_dir / "built"
    env = {"MBUILD_CACHE": str(arm_dir / "cache"), "MBUILD_JOBS": "1"}
    res = sub("build", arm_dir / "arm.yaml", "--data", arm_dir / "data", "--out", out, "--poses", "1", env=env)
    assert res.returncode == 0, res.stdout + res.stderr
    return out


def copy_built(built: Path, dest: Path) -> Path:
    shutil.copytree(built, dest, symlinks=True)
    return dest


@pytest.fixture(scope="module")
def synth(tmp_path_factory):
    """Two OpenSim models of tests/osim_synth (a ball joint; a wrap cylinder)."""
    import osim_synth

    folder = tmp_path_factory.mktemp("synth")
    return {n: osim_synth.build(n, folder) for n in ("ball", "wrap_cylinder")}


# --- 1. data loss: the output-folder contract ------------------------------------------------------

def _docs(p: Path) -> Path:
    p.mkdir(parents=True)
    (p / "thesis.docx").write_bytes(b"my thesis")
    return p


FOREIGN = {
    "a document": lambda p: _docs(p),
    "a hidden file": lambda p: (p.mkdir(), (p / ".notes").write_text("x")) and p,
    "an empty subfolder": lambda p: (p.mkdir(), (p / "sub").mkdir()) and p,
    "a symlink inside": lambda p: (p.mkdir(), (p / "l").symlink_to("/etc/hostname")) and p,
    "a stamp that is not JSON": lambda p: (p.mkdir(), (p / STAMP).write_text("{not json"), (p / "x").write_text("1")) and p,
    "a stamp of another program": lambda p: (p.mkdir(), (p / STAMP).write_text('{"schema": "other/1"}'),
                                             (p / "x").write_text("1")) and p,
    "a stamp that is a folder": lambda p: (p.mkdir(), (p / STAMP).mkdir(), (p / "x").write_text("1")) and p,
    "a stamp that is a link": lambda p: (p.mkdir(), (p / STAMP).symlink_to("/etc/hostname"), (p / "x").write_text("1")) and p,
}


@pytest.mark.parametrize("command", ["build", "convert", "keep-failed"])
@pytest.mark.parametrize("what", list(FOREIGN))
def test_foreign_folder_refused(tmp_path, arm_dir, synth, command, what):
    out = FOREIGN[what](tmp_path / "out")
    before = tree(out)
    if command == "build":
        res = mb("build", arm_dir / "arm.yaml", "--data", arm_dir / "data", "--out", out)
    elif command == "convert":
        res = mb("convert", synth["ball"], "--out", out, "--no-validate")
    else:
        res = mb("build", arm_dir / "arm.yaml", "--data", arm_dir / "data", "--out", tmp_path / "fresh",
                 "--keep-failed", out)
    res.clean(2, out, "not an mbuild output folder; choose an empty one or pass --force-into")
    assert tree(out) == before
    assert not (tmp_path / "fresh").exists()


@pytest.mark.parametrize("case", ["file", "symlink-folder", "symlink-dangling", "inside-data", "data-root",
                                  "holds-recipe", "holds-data", "recipe-folder-itself", "name-too-long"])
def test_build_out_refused(tmp_path, case):
    recipe = tiny_recipe(tmp_path)
    data = tmp_path / "data"
    out = {"file": tmp_path / "arm.yaml.out", "symlink-folder": tmp_path / "link", "symlink-dangling": tmp_path / "dangle",
           "inside-data": data / "meshes" / "out", "data-root": data, "holds-recipe": tmp_path,
           "holds-data": tmp_path, "recipe-folder-itself": recipe.parent, "name-too-long": tmp_path / ("x" * 300)}[case]
    if case == "file":
        out.write_text("precious")
    if case == "symlink-folder":
        (tmp_path / "target").mkdir()
        out.symlink_to(tmp_path / "target")
    if case == "symlink-dangling":
        out.symlink_to(tmp_path / "nowhere")
    before = tree(tmp_path)
    mb("build", recipe, "--data", data, "--out", out).clean(2, "--out")
    assert tree(tmp_path) == before


@pytest.mark.parametrize("case", ["model-folder", "geometry", "inside-geometry", "osim-file", "cwd-dot"])
def test_convert_never_writes_onto_its_source(tmp_path, synth, case, monkeypatch):
    src = tmp_path / "model"
    src.mkdir()
    osim = src / "m.osim"
    shutil.copyfile(synth["ball"], osim)
    (src / "Geometry").mkdir()
    (src / "Geometry" / "bone.vtp").write_text("<VTKFile/>")
    out = {"model-folder": src, "geometry": src / "Geometry", "inside-geometry": src / "Geometry" / "x",
           "osim-file": osim, "cwd-dot": Path(".")}[case]
    if case == "cwd-dot":
        monkeypatch.chdir(src)
    before = tree(src)
    res = mb("convert", osim, "--out", out, "--no-validate")
    assert res.code == 2 and "Traceback" not in res.text, res.text
    assert tree(src) == before


@pytest.mark.parametrize("where", ["/", "home", "repo", "repo-parent", "data-default", "env-data"])
def test_roots_refused(where, tmp_path, monkeypatch):
    monkeypatch.setenv("MBUILD_DATA", str(tmp_path))
    path = {"/": Path("/"), "home": Path.home(), "repo": REPO, "repo-parent": REPO.parent,
            "data-default": REPO.parent / "shared" / "data", "env-data": tmp_path}[where]
    if not path.exists():
        pytest.skip(f"{path} does not exist here")
    with pytest.raises(MbuildError) as e:
        outfolder.claim_folder(path, force_into=True)
    assert "refusing" in str(e.value) or "data root" in str(e.value)


@pytest.mark.parametrize("state", ["absent", "empty", "stamped"])
def test_allowed_folders(tmp_path, state):
    out = tmp_path / "out"
    if state != "absent":
        out.mkdir()
    if state == "stamped":
        (out / STAMP).write_text(json.dumps({"schema": "mbuild-stamp/2", "files": {}}))
    claim = outfolder.claim_folder(out, command="build")
    assert claim.path == out and (claim.stamp is not None) == (state == "stamped")


def test_folder_of_another_command_refused(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / STAMP).write_text(json.dumps({"schema": "mbuild-stamp/2", "command": "convert", "files": {}}))
    with pytest.raises(MbuildError, match="mbuild convert"):
        outfolder.claim_folder(out, command="build")


def _old(tmp: Path, files: dict, others: dict | None = None, stale=None, command="build") -> outfolder.Claim:
    out = tmp / "out"
    out.mkdir()
    listed = {}
    for rel, text in files.items():
        (out / rel).parent.mkdir(parents=True, exist_ok=True)
        (out / rel).write_text(text)
        listed[rel] = [len(text), sha256(out / rel)]
    oth = {}
    for rel, text in (others or {}).items():
        (out / rel).parent.mkdir(parents=True, exist_ok=True)
        (out / rel).write_text(text)
        oth[rel] = [len(text), sha256(out / rel), "analyse"]
    doc = {"schema": "mbuild-stamp/2", "command": command, "files": listed, "others": oth, "stale": stale or []}
    (out / STAMP).write_text(json.dumps(doc))
    return outfolder.claim_folder(out)


def _staging(tmp: Path, files: dict) -> Path:
    s = tmp / "staging"
    for rel, text in files.items():
        (s / rel).parent.mkdir(parents=True, exist_ok=True)
        (s / rel).write_text(text)
    s.mkdir(exist_ok=True)
    return s


@pytest.mark.parametrize("user_file", ["notes.txt", "analysis/mine.csv", "report/my.png", "meshes/extra.stl",
                                       "stages/deep/er/x.json", ".hidden"])
@pytest.mark.parametrize("changed", [False, True])
def test_carry_over_keeps_what_no_build_wrote(tmp_path, user_file, changed):
    claim = _old(tmp_path, {"arm.xml": "old", "report/validation.md": "v"},
                 others={"report/index.html": "page", "analysis/fig7.png": "png"})
    (claim.path / user_file).parent.mkdir(parents=True, exist_ok=True)
    (claim.path / user_file).write_text("mine")
    staging = _staging(tmp_path, {"arm.xml": "new" if changed else "old", "report/validation.md": "v2"})
    kept = outfolder.carry_over(claim, staging, outfolder.model_changed(claim.stamp, {
        "arm.xml": [3, sha256(staging / "arm.xml")], "report/validation.md": [2, "x"]}))
    assert (staging / user_file).read_text() == "mine"
    assert (staging / "report/index.html").read_text() == "page"
    assert set(kept["others"]) == {"report/index.html", "analysis/fig7.png"}
    assert kept["stale"] == (["analysis/fig7.png", "report/index.html"] if changed else [])
    assert (staging / "arm.xml").read_text() == ("new" if changed else "old")


@pytest.mark.parametrize("clash", ["arm.xml", "report/validation.md", "meshes/Base.stl"])
def test_carry_over_refuses_to_replace_a_users_file(tmp_path, clash):
    claim = _old(tmp_path, {"other.txt": "built"})
    (claim.path / clash).parent.mkdir(parents=True, exist_ok=True)
    (claim.path / clash).write_text("the user's")
    staging = _staging(tmp_path, {clash: "new output"})
    with pytest.raises(MbuildError, match="not written by mbuild"):
        outfolder.carry_over(claim, staging, True)
    assert (claim.path / clash).read_text() == "the user's"


def test_carry_over_replaces_another_commands_older_file(tmp_path):
    claim = _old(tmp_path, {"a.xml": "a"}, others={"report/render_lateral.png": "old render"})
    staging = _staging(tmp_path, {"report/render_lateral.png": "new"})
    kept = outfolder.carry_over(claim, staging, False)
    assert (staging / "report/render_lateral.png").read_text() == "new" and kept["others"] == {}


def test_stale_stays_stale_until_rewritten(tmp_path):
    claim = _old(tmp_path, {"a.xml": "a"}, others={"analysis/fig8.png": "x"}, stale=["analysis/fig8.png"])
    staging = _staging(tmp_path, {"a.xml": "a"})
    assert outfolder.carry_over(claim, staging, False)["stale"] == ["analysis/fig8.png"]
    # another command rewrites it: registered, no longer stale, the note goes
    shutil.rmtree(claim.path)
    shutil.copytree(staging, claim.path)
    (claim.path / STAMP).write_text(json.dumps({"schema": "mbuild-stamp/2", "files": {},
                                                "others": {"analysis/fig8.png": [1, "x", "analyse"]},
                                                "stale": ["analysis/fig8.png"]}))
    outfolder.write_stale_note(claim.path, ["analysis/fig8.png"], "mbuild analyse all")
    (claim.path / "analysis/fig8.png").write_text("fresh")
    outfolder.register(claim.path, ["analysis/fig8.png"], "analyse fig8")
    doc = json.loads((claim.path / STAMP).read_text())
    assert doc["stale"] == [] and doc["others"]["analysis/fig8.png"][2] == "analyse fig8"
    assert not (claim.path / outfolder.STALE_NOTE).exists()


def test_rebuild_carries_analyse_files_and_marks_them_stale(tmp_path, arm_dir):
    """A real rebuild: report/index.html and analysis/ (registered as analyse's) survive, the user's
    notes survive, and once the model changed both analyse files are listed in STALE.md."""
    recipe = tiny_recipe(tmp_path)
    out = tmp_path / "out"
    common = ("--data", tmp_path / "data", "--out", out, "--poses", "1")
    mb("build", recipe, *common).clean(0)
    (out / "report" / "index.html").write_text("<html>page</html>")
    (out / "analysis").mkdir()
    (out / "analysis" / "fig7.png").write_bytes(b"png")
    outfolder.register(out, ["report/index.html", "analysis/fig7.png"], "analyse all")
    (out / "my-notes.txt").write_text("mine")
    doc = yaml.safe_load(recipe.read_text())
    doc["bodies"][1]["joint"]["centre"][0] += 0.001  # the model changes
    recipe.write_text(yaml.safe_dump(doc, sort_keys=False))
    mb("build", recipe, *common).clean(0, "built")
    assert (out / "report" / "index.html").read_text() == "<html>page</html>"
    assert (out / "analysis" / "fig7.png").read_bytes() == b"png"
    assert (out / "my-notes.txt").read_text() == "mine"
    stamp = json.loads((out / STAMP).read_text())
    assert stamp["stale"] == ["analysis/fig7.png", "report/index.html"]
    assert "report/index.html" in (out / outfolder.STALE_NOTE).read_text()
    # --force-into an unstamped folder keeps its files; a clash with an output is refused
    docs = _docs(tmp_path / "docs")
    mb("build", recipe, "--data", tmp_path / "data", "--out", docs, "--poses", "1", "--force-into").clean(0)
    assert (docs / "thesis.docx").read_bytes() == b"my thesis" and (docs / "arm.xml").is_file()
    clash = _docs(tmp_path / "clash")
    (clash / "arm.urdf").write_text("my urdf")
    mb("build", recipe, "--data", tmp_path / "data", "--out", clash, "--poses", "1", "--force-into").clean(
        2, "arm.urdf", "not written by mbuild")
    assert (clash / "arm.urdf").read_text() == "my urdf" and sorted(os.listdir(clash)) == ["arm.urdf", "thesis.docx"]


def test_convert_writes_a_stamp_and_keeps_foreign_files(tmp_path, synth):
    out = tmp_path / "conv"
    mb("convert", synth["ball"], "--out", out, "--no-validate").clean(0)
    doc = json.loads((out / STAMP).read_text())
    assert doc["command"] == "convert" and atomic.matches(out, doc["files"]) and "ball.xml" in doc["files"]
    (out / "keep.txt").write_text("mine")
    mb("convert", synth["ball"], "--out", out, "--no-validate").clean(0)
    assert (out / "keep.txt").read_text() == "mine"
    # a build into a conversion's folder is refused
    recipe = tiny_recipe(tmp_path)
    mb("build", recipe, "--data", tmp_path / "data", "--out", out).clean(2, "mbuild convert")


# single-file outputs
FOREIGN_FILES = {
    "text": b"my notes\n",
    "yaml": b"files: {}\n",
    "json-other": b'{"a": 1}\n',
    "binary": bytes(range(256)),
    "empty": b"",
    "recipe-by-hand": b"schema: mbuild-osim-conversion/1\nname: x\n",
}


@pytest.mark.parametrize("kind", list(FOREIGN_FILES))
@pytest.mark.parametrize("command", ["import-osim", "sources-lock", "simulate-json", "import-sdf"])
def test_single_file_outputs_replace_only_mbuilds(tmp_path, synth, built, kind, command):
    target = tmp_path / "target.out"
    target.write_bytes(FOREIGN_FILES[kind])
    if command == "import-osim":
        res = mb("import", "osim", synth["ball"], "--out", target)
    elif command == "sources-lock":
        res = mb("sources", "lock", "--manifest", target, "--data", built.parent / "data")
    elif command == "simulate-json":
        res = mb("simulate", built, "--seconds", "0.01", "--json", target)
    else:
        sdf = tmp_path / "m.sdf"
        sdf.write_text("<sdf/>")
        res = mb("import", "sdf", sdf, "--out", target, "--data", built.parent / "data")
    res.clean(2, target, "not written by mbuild")
    assert target.read_bytes() == FOREIGN_FILES[kind]


@pytest.mark.parametrize("case", ["osim-itself", "recipe-dir", "symlink", "fifo", "folder"])
def test_import_osim_out_refused(tmp_path, synth, case):
    osim = tmp_path / "m.osim"
    shutil.copyfile(synth["ball"], osim)
    out = {"osim-itself": osim, "recipe-dir": tmp_path, "symlink": tmp_path / "l.yaml", "fifo": tmp_path / "f.yaml",
           "folder": tmp_path / "d"}[case]
    if case == "symlink":
        (tmp_path / "target.txt").write_text("t")
        out.symlink_to(tmp_path / "target.txt")
    if case == "fifo":
        os.mkfifo(out)
    if case == "folder":
        out.mkdir()
    before = tree(tmp_path)
    res = mb("import", "osim", osim, "--out", out)
    assert res.code == 2 and "Traceback" not in res.text, res.text
    assert tree(tmp_path) == before


def test_import_osim_replaces_its_own_recipe(tmp_path, synth):
    out = tmp_path / "r.yaml"
    mb("import", "osim", synth["ball"], "--out", out).clean(0)
    first = out.read_text()
    mb("import", "osim", synth["ball"], "--out", out).clean(0)
    assert out.read_text() == first


@pytest.mark.parametrize("case", ["the-recipe", "the-model-file", "the-stamp", "the-manifest"])
def test_outputs_onto_inputs_refused(tmp_path, built, case):
    b = copy_built(built, tmp_path / "b")
    if case == "the-recipe":
        recipe = tmp_path / "r.yaml"
        shutil.copyfile(built.parent / "arm.yaml", recipe)
        before = recipe.read_bytes()
        mb("sources", "lock", recipe, "--manifest", recipe, "--data", built.parent / "data").clean(2)
        assert recipe.read_bytes() == before
        return
    target = {"the-model-file": b / "arm.xml", "the-stamp": b / STAMP, "the-manifest": b / "arm.urdf"}[case]
    before = target.read_bytes()
    mb("simulate", b, "--seconds", "0.01", "--json", target).clean(2, "--json")
    assert target.read_bytes() == before


def test_simulate_json_replaces_its_own(tmp_path, built):
    b = copy_built(built, tmp_path / "b")
    out = tmp_path / "r.json"
    # the tiny arm tips over in 10 ms (verdict FAILED, exit 1): a verdict, not an error; the contract
    # checked here is the JSON file's
    mb("simulate", b, "--seconds", "0.01", "--json", out).ran()
    assert json.loads(out.read_text())["engine"] == "mujoco"
    mb("simulate", b, "--seconds", "0.01", "--json", out).ran()


@pytest.mark.parametrize("case", ["foreign", "stamped-by-simulate", "inside-build"])
def test_simulate_frames_folder(tmp_path, built, case, monkeypatch):
    b = copy_built(built, tmp_path / "b")
    frames = {"foreign": _docs(tmp_path / "frames"), "stamped-by-simulate": tmp_path / "frames2",
              "inside-build": b}[case]
    if case == "foreign":
        before = tree(frames)
        mb("simulate", b, "--seconds", "0.01", "--frames", frames).clean(2, "not an mbuild output folder")
        assert tree(frames) == before
    elif case == "inside-build":
        mb("simulate", b, "--seconds", "0.01", "--frames", frames).clean(2, "--frames")
    else:  # offscreen rendering may be unavailable; the contract is checked through claim_part
        owner, snap = outfolder.claim_part(frames, "--frames")
        frames.mkdir()
        (frames / "frame_0000.png").write_bytes(b"png")
        outfolder.finish_part(owner, snap, "simulate --frames")
        assert outfolder.stamp_doc(frames)["command"] == "simulate --frames"
        outfolder.claim_part(frames, "--frames")  # its own folder again: allowed


@pytest.mark.parametrize("name", ["moment_arms/moment_arms.csv", "fig7.png", "fig9.csv", "simulate_mujoco.json"])
def test_analyse_never_replaces_a_users_file(tmp_path, built, name):
    b = copy_built(built, tmp_path / "b")
    (b / "analysis" / name).parent.mkdir(parents=True, exist_ok=True)
    (b / "analysis" / name).write_text("mine")
    mb("analyse", "all", built.parent / "arm.yaml", "--build", b, "--data", built.parent / "data").clean(
        2, f"analysis/{name}", "not written by mbuild")
    assert (b / "analysis" / name).read_text() == "mine"


# --- 2. faults named: OSError, read-only destinations, the error log ----------------------------

FAULTS = [errno.ENOSPC, errno.EFBIG, errno.EACCES, errno.EROFS, errno.EMFILE, errno.ENAMETOOLONG, errno.EIO,
          errno.EDQUOT, errno.EPERM, errno.ENFILE]


@pytest.mark.parametrize("err", FAULTS, ids=[errno.errorcode[e] for e in FAULTS])
def test_write_fault_named(tmp_path, monkeypatch, err, built):
    """A failing write (no file name in the OSError, as a full disk gives) is exit 2 naming the file
    and what to do; no temporary file is left."""
    real_fdopen = os.fdopen

    class Failing:
        def __init__(self, f):
            self.f = f

        def __enter__(self):
            return self

        def __exit__(self, *a):
            self.f.close()

        def write(self, data):
            raise OSError(err, os.strerror(err))

    monkeypatch.setattr(atomic.os, "fdopen", lambda fd, *a, **k: Failing(real_fdopen(fd, *a, **k)))
    target = tmp_path / "m.yaml"
    res = mb("sources", "lock", "--manifest", target, "--data", built.parent / "data")
    res.clean(2, target, os.strerror(err))
    assert outfolder.advice(OSError(err, "x")) in res.err
    assert not list(tmp_path.glob(".m.yaml.*"))


@pytest.mark.parametrize("err", FAULTS, ids=[errno.errorcode[e] for e in FAULTS])
def test_any_oserror_is_exit_2(monkeypatch, err, tmp_path):
    def boom(*a, **k):
        raise OSError(err, os.strerror(err), str(tmp_path / "somewhere"))

    monkeypatch.setattr("mbuild.inputs.recipe.check_only", boom)
    mb("check", tmp_path / "r.yaml").clean(2, tmp_path / "somewhere")


@pytest.mark.parametrize("exc", [MemoryError(), RuntimeError("std::bad_alloc")], ids=["MemoryError", "bad_alloc"])
def test_out_of_memory_is_exit_2(monkeypatch, exc, tmp_path):
    def boom(*a, **k):
        raise exc

    monkeypatch.setattr("mbuild.inputs.recipe.check_only", boom)
    mb("check", tmp_path / "r.yaml").clean(2, "out of memory")


def test_error_log_never_follows_a_planted_link(tmp_path, monkeypatch):
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    log = tmp_path / "xdg" / "mbuild" / "last-error.log"
    log.parent.mkdir(parents=True)
    log.symlink_to(victim)
    monkeypatch.setenv("MBUILD_TEST_INTERNAL_ERROR", "cli")
    res = mb("schema")
    assert res.code == 3 and victim.read_text() == "precious"
    assert not log.is_symlink() and "Traceback" in log.read_text()


@pytest.mark.parametrize("plant", ["link-folder", "foreign-mode", "file"])
def test_fallback_error_log_is_private(tmp_path, monkeypatch, plant):
    monkeypatch.setenv("XDG_CACHE_HOME", "/proc/none")  # the first choice fails
    monkeypatch.setattr(tempfile, "gettempdir", lambda: str(tmp_path))
    folder = tmp_path / f"mbuild-{os.getuid()}"
    victim = tmp_path / "victim"
    victim.mkdir()
    if plant == "link-folder":
        folder.symlink_to(victim)
    elif plant == "foreign-mode":
        folder.mkdir(mode=0o777)
        os.chmod(folder, 0o777)
    else:
        folder.write_text("x")
    monkeypatch.setenv("MBUILD_TEST_INTERNAL_ERROR", "cli")
    res = mb("schema")
    assert res.code == 3 and "could not be saved" in res.err
    assert list(victim.iterdir()) == []


def test_fallback_error_log_written_once_per_run(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", "/proc/none")
    monkeypatch.setattr(tempfile, "gettempdir", lambda: str(tmp_path))
    monkeypatch.setenv("MBUILD_TEST_INTERNAL_ERROR", "cli")
    assert mb("schema").code == 3
    folder = tmp_path / f"mbuild-{os.getuid()}"
    assert stat.S_IMODE(folder.stat().st_mode) == 0o700 and len(list(folder.iterdir())) == 1


# permissions, as a real non-root user
needs_fork = pytest.mark.skipif(not hasattr(os, "fork"), reason="needs fork")


@pytest.fixture(scope="module")
def warm(arm_dir, tmp_path_factory):
    """The stages run once here, so that every module they import late is imported before a child
    drops to a user that cannot read the interpreter's own folder."""
    from mbuild.stages import pipeline

    old = os.environ.get("MBUILD_CACHE")
    os.environ["MBUILD_CACHE"] = str(tmp_path_factory.mktemp("warm-cache"))
    try:
        pipeline.load(arm_dir / "arm.yaml", str(arm_dir / "data"), log=lambda s: None)
    finally:
        os.environ["MBUILD_CACHE"] = old or ""


@pytest.fixture
def ro(pub, warm):
    """A read-only folder (root's, 0555) in the public folder, holding a stamped build."""
    d = Path(tempfile.mkdtemp(dir=pub))
    os.chmod(d, 0o755)
    ro = d / "ro"
    ro.mkdir()
    yield ro
    shutil.rmtree(d, ignore_errors=True)


def _writable_env(where: Path) -> dict:
    """A cache, an error-log home and a scratch folder `w` that the non-root child may write."""
    for name in ("cache", "xdg", "w"):
        (where / name).mkdir(exist_ok=True)
        os.chmod(where / name, 0o777)
    return {"MBUILD_CACHE": str(where / "cache"), "XDG_CACHE_HOME": str(where / "xdg")}


def _public_build(built: Path, where: Path) -> Path:
    b = copy_built(built, where / "b")
    shutil.copyfile(built.parent / "arm.yaml", where / "arm.yaml")
    shutil.copytree(built.parent / "data", where / "data")
    shutil.copytree(built.parent / "sources", where / "sources")
    for p in [where, *where.rglob("*")]:
        os.chmod(p, 0o755 if p.is_dir() else 0o644)
    return b


@needs_fork
@pytest.mark.parametrize("case", ["build-out", "convert-out", "import-out", "lock-manifest", "simulate-json",
                                  "simulate-frames", "analyse-readonly-build", "cache-readonly", "keep-failed"])
def test_readonly_destination_found_before_the_work(ro, built, synth, case):
    where = ro.parent
    b = _public_build(built, where)
    shutil.copyfile(synth["ball"], where / "ball.osim")
    os.chmod(where / "ball.osim", 0o644)
    os.chmod(ro, 0o555)
    env = _writable_env(where)
    recipe, data = where / "arm.yaml", where / "data"
    if case == "build-out":
        res = as_nobody("build", recipe, "--data", data, "--out", ro / "out", env=env)
    elif case == "keep-failed":
        res = as_nobody("build", recipe, "--data", data, "--out", where / "w" / "o", "--keep-failed", ro / "k",
                        env=env)
    elif case == "convert-out":
        res = as_nobody("convert", where / "ball.osim", "--out", ro / "out", "--no-validate", env=env)
    elif case == "import-out":
        res = as_nobody("import", "osim", where / "ball.osim", "--out", ro / "r.yaml", env=env)
    elif case == "lock-manifest":
        res = as_nobody("sources", "lock", "--manifest", ro / "m.yaml", "--data", data, env=env)
    elif case == "simulate-json":
        res = as_nobody("simulate", b, "--seconds", "0.01", "--json", ro / "r.json", env=env)
    elif case == "simulate-frames":
        res = as_nobody("simulate", b, "--seconds", "0.01", "--frames", ro / "frames", env=env)
    elif case == "analyse-readonly-build":
        os.chmod(b, 0o555)
        for sub_ in ("report", "analysis"):
            if (b / sub_).is_dir():
                os.chmod(b / sub_, 0o555)
        t = time.perf_counter()
        res = as_nobody("analyse", "all", recipe, "--build", b, "--data", data, env=env)
        assert time.perf_counter() - t < 20  # refused before the stages and figures
    else:
        os.chmod(where / "cache", 0o555)
        res = as_nobody(cache.check, env=env)  # what the first stage's look-up runs
        assert "MBUILD_CACHE" in res.err
    res.clean(2)
    assert any(w in res.err for w in ("read-only", "Permission denied", "cannot", "permission")), res.err
    assert list(ro.iterdir()) == []


@needs_fork
@pytest.mark.parametrize("case", ["recipe", "mesh", "manifest", "osim", "data-root", "stamp", "model-file"])
def test_unreadable_inputs_named(ro, built, synth, case):
    where = ro.parent
    b = _public_build(built, where)
    shutil.copyfile(synth["ball"], where / "ball.osim")
    env = _writable_env(where)
    recipe, data = where / "arm.yaml", where / "data"
    target = {"recipe": recipe, "mesh": data / "meshes" / "Lower.stl", "manifest": where / "sources" / "manifest.yaml",
              "osim": where / "ball.osim", "data-root": data / "meshes", "stamp": b / STAMP,
              "model-file": b / "arm.xml"}[case]
    os.chmod(target, 0)  # no one but root may read it (the owner neither, if the tests run as a user)
    if case == "osim":
        res = as_nobody("convert", target, "--out", where / "w" / "o", "--no-validate", env=env)
    elif case in ("stamp", "model-file"):
        res = as_nobody("simulate", b, "--seconds", "0.01", env=env)
    else:
        res = as_nobody("check", recipe, "--data", data, env=env)
    res.clean(2)
    assert str(target.name) in res.err or str(target) in res.err or "stamp" in res.err, res.err


# --- 3. limits: setrlimit in a subprocess -----------------------------------------------------------

def _limit(kind, value):
    def set_it():
        resource.setrlimit(kind, (value, value))
    return set_it


@pytest.mark.parametrize("command", ["import-osim", "convert"])
def test_file_size_limit(tmp_path, synth, command):
    out = tmp_path / ("r.yaml" if command == "import-osim" else "conv")
    args = (["import", "osim", synth["ball"], "--out", out] if command == "import-osim"
            else ["convert", synth["ball"], "--out", out, "--no-validate"])
    res = sub(*args, preexec=_limit(resource.RLIMIT_FSIZE, 1500), env={"MBUILD_CACHE": str(tmp_path / "c")})
    assert res.returncode == 2, res.stdout + res.stderr
    assert "Traceback" not in res.stderr and "File too large" in res.stderr and "ulimit -f" in res.stderr
    assert not out.exists() and not list(tmp_path.glob(".*staging*"))


def test_file_size_limit_keeps_the_previous_output(tmp_path, synth):
    out = tmp_path / "conv"
    mb("convert", synth["ball"], "--out", out, "--no-validate").clean(0)
    before = tree(out)
    res = sub("convert", synth["wrap_cylinder"], "--out", out, "--no-validate", "--force-into",
              preexec=_limit(resource.RLIMIT_FSIZE, 3000))
    assert res.returncode == 2 and "Traceback" not in res.stderr, res.stderr
    assert tree(out) == before


def test_descriptor_limit(tmp_path, synth):
    res = sub("import", "osim", synth["ball"], "--out", tmp_path / "r.yaml", preexec=_limit(resource.RLIMIT_NOFILE, 12))
    assert res.returncode in (0, 2), res.stdout + res.stderr
    assert "Traceback" not in res.stderr and "internal error" not in res.stderr


@pytest.mark.parametrize("mb_limit", [300, 500, 700])
def test_memory_limit(tmp_path, synth, mb_limit):
    res = sub("convert", synth["ball"], "--out", tmp_path / "c", "--no-validate",
              preexec=_limit(resource.RLIMIT_AS, mb_limit << 20))
    assert res.returncode in (0, 2), res.stdout + res.stderr
    assert "Traceback" not in res.stderr and "internal error" not in res.stderr and res.returncode != -6
    if res.returncode == 2:
        assert not (tmp_path / "c").exists()


# --- 4. kills and Ctrl-C ------------------------------------------------------------------------------

def _popen(args, env):
    e = {**os.environ, "PYTHONPATH": str(REPO), "PYTHONUNBUFFERED": "1", **env}
    return subprocess.Popen([PY, "-m", "mbuild.cli", *map(str, args)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=e, cwd=REPO)


def _wait_for(proc, word: str, limit: float = 60.0) -> None:
    t = time.monotonic()
    buf = ""
    while time.monotonic() - t < limit:
        line = proc.stderr.readline()
        if not line and proc.poll() is not None:
            break
        buf += line
        if word in line:
            return
    proc.kill()
    raise AssertionError(f"never saw {word!r}: {buf}")


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL], ids=["ctrl-c", "kill"])
def test_interrupted_convert_leaves_the_old_folder(tmp_path, synth, sig):
    out = tmp_path / "conv"
    mb("convert", synth["ball"], "--out", out, "--no-validate").clean(0)
    before = tree(out)
    p = _popen(["convert", synth["wrap_cylinder"], "--out", out, "--no-validate"],
               {"MBUILD_TEST_PAUSE": "before-swap=30"})
    _wait_for(p, "test-pause: before-swap")
    t = time.monotonic()
    p.send_signal(sig)
    p.wait(timeout=10)
    assert time.monotonic() - t < 2.0
    if sig == signal.SIGINT:
        assert p.returncode == 130 and "aborted" in p.stderr.read()
    assert tree(out) == before
    mb("convert", synth["ball"], "--out", out, "--no-validate").clean(0)  # the next run recovers
    assert not [p for p in tmp_path.iterdir() if ".staging-" in p.name or ".old-" in p.name]


def test_ctrl_c_cancels_the_sensitivity_pool(monkeypatch):
    from mbuild.analysis import sensitivity as sa

    started = []

    def slow_pair(*a, **k):
        started.append(1)
        time.sleep(0.3)
        return None

    monkeypatch.setattr(sa, "Kinematics", lambda model: None)
    monkeypatch.setattr(sa, "pairs", lambda model, m, j: [(type("M", (), {"name": f"m{i}"})(), "d") for i in range(60)])
    monkeypatch.setattr(sa, "analyse_pair", slow_pair)

    def progress(i, n, what):
        raise KeyboardInterrupt

    t = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        sa.analyse(None, progress=progress, workers=2)
    assert time.monotonic() - t < 2.0 and len(started) <= 4


def test_ctrl_c_kills_the_build_worker(monkeypatch):
    from mbuild.engines.worker import Background

    monkeypatch.setenv("MBUILD_JOBS", "2")
    t = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        with Background() as bg:
            bg.submit(time.sleep, 30.0)
            raise KeyboardInterrupt
    assert time.monotonic() - t < 5.0


def test_fifo_input_does_not_block(tmp_path):
    fifo = tmp_path / "m.osim"
    os.mkfifo(fifo)
    t = time.monotonic()
    res = sub("convert", fifo, "--out", tmp_path / "o", timeout=30)
    assert res.returncode == 2 and "not a regular file" in res.stderr and time.monotonic() - t < 30


# --- 5. hostile .osim numbers ---------------------------------------------------------------------

def _mutate(src: Path, dest: Path, tag: str, text: str, nth: int = 0) -> Path:
    s = src.read_text()
    start = -1
    for _ in range(nth + 1):
        start = s.index(f"<{tag}>", start + 1)
    end = s.index(f"</{tag}>", start)
    dest.write_text(s[:start] + f"<{tag}>{text}" + s[end:])
    return dest


BAD_NUMBERS = [
    ("ball", "gravity", "a b c"), ("ball", "gravity", "0 0"), ("ball", "gravity", ""), ("ball", "gravity", "0 -9.8 0 1"),
    ("ball", "gravity", "nan 0 0"), ("ball", "gravity", "0 1e400 0"), ("ball", "gravity", "0 -1e5 0"),
    ("ball", "range", "5"), ("ball", "range", "1 2 3"), ("ball", "range", "-1e308 1e308"), ("ball", "range", "x y"),
    ("ball", "range", "2 1"), ("ball", "range", "nan 1"), ("ball", "range", "-inf 0"), ("ball", "range", ""),
    ("wrap_cylinder", "radius", "--1"), ("wrap_cylinder", "radius", "0"), ("wrap_cylinder", "radius", "-0.1"),
    ("wrap_cylinder", "radius", "inf"), ("wrap_cylinder", "radius", ""), ("wrap_cylinder", "radius", "0.1 0.2"),
    ("wrap_cylinder", "length", "-1"), ("wrap_cylinder", "length", "abc"),
    ("wrap_cylinder", "xyz_body_rotation", "0 0"), ("wrap_cylinder", "xyz_body_rotation", "1e300 0 0"),
    ("ball", "inertia", "1 2 3"), ("ball", "inertia", "nan 0 0 0 0 0"), ("ball", "inertia", "0.01 0.01 x 0 0 0"),
    ("ball", "mass", "-1"), ("ball", "mass", "abc"), ("ball", "mass", "1 2"), ("ball", "mass", "inf"),
    ("ball", "mass_center", "0 0"), ("ball", "mass_center", "0 nan 0"),
    ("ball", "location", "1 2"), ("ball", "location", "1 2 3 4"), ("ball", "location", "0 1e7 0"),
    ("ball", "translation", "0,0,0"), ("ball", "orientation", "0 0 zero"),
    ("ball", "default_value", "abc"), ("ball", "default_value", "nan"),
    ("ball", "optimal_fiber_length", "0"), ("ball", "optimal_fiber_length", "-0.1"),
    ("ball", "max_isometric_force", "-5"), ("ball", "tendon_slack_length", "x"),
    ("ball", "pennation_angle_at_optimal", "-0.1"), ("ball", "scale_factors", "1 1"),
]


@pytest.mark.parametrize("model,tag,text", BAD_NUMBERS, ids=[f"{m}-{t}-{x!r}" for m, t, x in BAD_NUMBERS])
def test_osim_numbers_checked_before_opensim(tmp_path, synth, model, tag, text):
    bad = _mutate(synth[model], tmp_path / "bad.osim", tag, text)
    res = mb("convert", bad, "--out", tmp_path / "out", "--no-validate")
    res.clean(2, bad, tag)
    assert not (tmp_path / "out").exists()


GOOD_NUMBERS = [("ball", "gravity", "0 -9.81 0"), ("ball", "gravity", " 0  -9.81\n 0 "), ("ball", "range", "-1 1"),
                ("ball", "range", "-99999.9 99999.9"), ("wrap_cylinder", "radius", "1e-3"), ("ball", "mass", "0"),
                ("ball", "inertia", "0 0 0 0 0 0"), ("ball", "location", "1e-3 -2E-2 +3")]


@pytest.mark.parametrize("model,tag,text", GOOD_NUMBERS, ids=[f"{m}-{t}-{x!r}" for m, t, x in GOOD_NUMBERS])
def test_osim_good_numbers_pass_the_check(tmp_path, synth, model, tag, text):
    from mbuild.inputs.osim import _check_document

    _check_document(_mutate(synth[model], tmp_path / "ok.osim", tag, text))


NOT_OSIM = {
    "empty": b"",
    "binary": bytes(range(256)) * 4,
    "not-opensim": b"<root><Model/></root>",
    "xxe": b'<?xml version="1.0"?><!DOCTYPE d [<!ENTITY x SYSTEM "file:///etc/passwd">]><OpenSimDocument>'
           b'<Model name="&x;"/></OpenSimDocument>',
    "laughs": b'<?xml version="1.0"?><!DOCTYPE l [<!ENTITY a "aaaaaaaaaa"><!ENTITY b "&a;&a;&a;&a;&a;&a;&a;&a;&a;&a;">'
              b'<!ENTITY c "&b;&b;&b;&b;&b;&b;&b;&b;&b;&b;"><!ENTITY d "&c;&c;&c;&c;&c;&c;&c;&c;&c;&c;">]>'
              b'<OpenSimDocument><Model name="&d;"/></OpenSimDocument>',
    "truncated": b'<?xml version="1.0"?><OpenSimDocument><Model name="x"><BodySet>',
}


@pytest.mark.parametrize("kind", list(NOT_OSIM))
def test_not_an_osim_model(tmp_path, kind):
    f = tmp_path / "m.osim"
    f.write_bytes(NOT_OSIM[kind])
    res = mb("convert", f, "--out", tmp_path / "out", "--no-validate")
    assert res.code == 2 and "Traceback" not in res.text and "root:x:0" not in res.text, res.text
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("kind", ["fifo", "folder", "dev-null", "dev-zero", "missing", "socket"])
@pytest.mark.parametrize("command", ["convert", "import-osim", "build", "check", "lock"])
def test_special_files_as_input(tmp_path, kind, command):
    p = tmp_path / ("in.osim" if command in ("convert", "import-osim") else "in.yaml")
    if kind == "fifo":
        os.mkfifo(p)
    elif kind == "folder":
        p.mkdir()
    elif kind == "socket":
        import socket

        s = socket.socket(socket.AF_UNIX)
        s.bind(str(p))
    else:
        p = Path({"dev-null": "/dev/null", "dev-zero": "/dev/zero", "missing": tmp_path / "none"}[kind])
    args = {"convert": ["convert", p, "--out", tmp_path / "out"], "import-osim": ["import", "osim", p, "--out", tmp_path / "r.yaml"],
            "build": ["build", p, "--out", tmp_path / "out"], "check": ["check", p],
            "lock": ["sources", "lock", p, "--manifest", tmp_path / "m.yaml"]}[command]
    done = {}
    t = threading.Thread(target=lambda: done.setdefault("res", mb(*args)), daemon=True)
    t.start()
    t.join(20)
    if t.is_alive() and kind == "fifo":  # unblock it, then fail
        with open(p, "wb"):
            pass
        t.join(5)
        pytest.fail(f"{command} blocked on a FIFO")
    done["res"].clean(2)
    assert not (tmp_path / "out").exists()


# --- 6. hostile options ----------------------------------------------------------------------------

BAD_OPTIONS = [
    ["simulate", "X", "--seconds", v] for v in ("nan", "inf", "-inf", "-1", "0", "1e9", "abc", "", "3601", "1e400")
] + [
    ["simulate", "X", "--seed", v] for v in ("-5", "1.5", "abc", "nan", "1e3", "99999999999999999999999")
] + [
    ["simulate", "X", "--drop", v] for v in ("nan", "-1", "inf", "11", "x")
] + [
    ["simulate", "X", "--excite", v] for v in ("random:1e:0.1", "random:2:0.1", "random:0.5:0", "random:0.5:-1",
                                              "random:0.5:nan", "random:nan:0.1", "random:0.5:inf", "random",
                                              "random:0.5", "random:0.5:0.1:3", "A=2", "A=nan", "=0.5", "A",
                                              "A=0.5,B", "A=-0.1", "A=0x1", "random::")
] + [
    ["simulate", "X", "--engine", v] for v in ("bullet", "", "MUJOCO")
] + [
    ["build", "r.yaml", "--poses", v] for v in ("0", "-1", "nan", "1.5", "x")
] + [
    ["validate", "r.yaml", "--poses", v] for v in ("0", "abc")
] + [
    ["analyse", "sensitivity", "r.yaml", "--ci-width", v] for v in ("nan", "0", "-1", "inf", "2")
] + [
    ["analyse", "sensitivity", "r.yaml", "--samples", v] for v in ("0", "-3", "nan")
] + [
    ["analyse", "moment-arms", "r.yaml", "--poses", v] for v in ("1", "0", "inf")
] + [
    ["convert", "m.osim", "--out", "o", "--to", v] for v in ("", "pdf", "mjcf,,pdf")
] + [
    ["analyse", "all", "r.yaml", "--only", "fig12"],
]


@pytest.mark.parametrize("args", BAD_OPTIONS, ids=[" ".join(a[1:]) if a[0] != "simulate" else " ".join(a[2:])
                                                    for a in BAD_OPTIONS])
def test_bad_option_values_refused(tmp_path, monkeypatch, args):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "m.osim").write_text("<OpenSimDocument><Model/></OpenSimDocument>")
    res = mb(*args)
    res.clean(2)
    assert not (tmp_path / "o").exists() and not (tmp_path / "build").exists()


@pytest.mark.parametrize("value", ["0.001", "2", "3600"])
def test_seconds_accepted_up_to_the_bound(value):
    assert cli.Number(0.0, 3600.0, lo_open=True).convert(value, None, None) == float(value)


def test_long_simulation_shows_progress(tmp_path, built):
    b = copy_built(built, tmp_path / "b")
    res = mb("simulate", b, "--seconds", "0.2")
    assert res.code in (0, 1) and res.out.count("mujoco: ") >= 9, res.text


# --- 7. corrupted builds and caches ---------------------------------------------------------------

def _edit(path: Path, fn):
    path.write_text(fn(path.read_text()))


CORRUPT = {
    "truncated-mjcf": lambda b: (b / "arm.xml").write_text((b / "arm.xml").read_text()[:200]),
    "nan-pos": lambda b: _edit(b / "arm.xml", lambda s: re.sub(r'pos="[^"]*"', 'pos="nan 0 0"', s, count=1)),
    "timestep-10": lambda b: _edit(b / "arm.xml", lambda s: re.sub(r'timestep="[^"]*"', 'timestep="10"', s, count=1)),
    "mjcf-deleted": lambda b: (b / "arm.xml").unlink(),
    "mesh-changed": lambda b: (b / "meshes" / "Lower.stl").write_bytes(b"solid x\nendsolid x\n"),
    "stamp-failed": lambda b: _edit(b / STAMP, lambda s: s.replace('"passed": true', '"passed": false')),
    "stamp-missing": lambda b: (b / STAMP).unlink(),
    "stamp-garbage": lambda b: (b / STAMP).write_text("\x00\x01garbage"),
    "stamp-empty": lambda b: (b / STAMP).write_text(""),
    "stamp-list": lambda b: (b / STAMP).write_text("[1, 2]"),
    "stamp-files-null": lambda b: _edit(b / STAMP, lambda s: json.dumps({**json.loads(s), "files": None})),
    "stamp-escape": lambda b: _edit(b / STAMP, lambda s: json.dumps({**json.loads(s), "files": {"../x": [1, "a"]}})),
    "sidecar-changed": lambda b: _edit(b / "arm.muscles.yaml", lambda s: s + "\n# edited\n"),
}


@pytest.mark.parametrize("case", list(CORRUPT))
def test_simulate_refuses_a_modified_build(tmp_path, built, case):
    b = copy_built(built, tmp_path / "b")
    CORRUPT[case](b)
    mb("simulate", b, "--seconds", "0.01").clean(2, "--trust-edits" if case != "stamp-escape" else "")


@pytest.mark.parametrize("case", ["nan-pos", "timestep-10", "truncated-mjcf"])
def test_trusted_edits_still_checked_by_mujoco(tmp_path, built, case):
    b = copy_built(built, tmp_path / "b")
    CORRUPT[case](b)
    mb("simulate", b, "--seconds", "0.01", "--trust-edits").clean(2, "arm.xml")


@pytest.mark.parametrize("case", ["truncated-mjcf", "stamp-failed", "stamp-missing", "stamp-garbage", "mesh-changed",
                                  "report-garbage", "report-list", "report-missing", "other-recipe"])
def test_analyse_refuses_a_broken_build(tmp_path, built, case):
    b = copy_built(built, tmp_path / "b")
    recipe = built.parent / "arm.yaml"
    if case == "report-garbage":
        (b / "report" / "validation.json").write_text("{garbage")
    elif case == "report-list":
        (b / "report" / "validation.json").write_text("[]")
    elif case == "report-missing":
        (b / "report" / "validation.json").unlink()
    elif case == "other-recipe":
        recipe = tiny_recipe(tmp_path / "r", name="other")
    else:
        CORRUPT[case](b)
    before = tree(b)
    res = mb("analyse", "all", recipe, "--build", b, "--data", recipe.parent / "data", "--only", "moment-arms")
    if case == "other-recipe" and res.code == 0:
        pytest.fail("a build of another recipe was analysed")
    res.clean(2)
    assert tree(b) == before


CACHE_ENTRIES = {
    "empty": "",
    "spaces": "   \n",
    "truncated": '{"schema": "mbuild-cache/1", "key": "k", "sha',
    "not-json": "\x00\x01\x02",
    "schema-less-dict": '{"mass": 1.0}',
    "schema-less-list": "[1, 2, 3]",
    "wrong-key": None,
    "bad-checksum": None,
    "number": "42",
    "null": "null",
    "other-schema": '{"schema": "mbuild-cache/0", "doc": {}}',
}


@pytest.mark.parametrize("kind", list(CACHE_ENTRIES))
def test_cache_entry_recomputed(tmp_path, kind, capsys):
    folder = Path(os.environ["MBUILD_CACHE"])
    folder.mkdir(parents=True, exist_ok=True)
    cache.store("stage", "k", {"value": 1})
    path = folder / "stage-k.json"
    text = CACHE_ENTRIES[kind]
    if kind == "wrong-key":
        doc = json.loads(path.read_text())
        doc["key"] = "other"
        text = json.dumps(doc)
    elif kind == "bad-checksum":
        doc = json.loads(path.read_text())
        doc["doc"]["value"] = 2  # edited by hand
        text = json.dumps(doc)
    path.write_text(text)
    assert cache.load("stage", "k") is None
    assert "recomputing" in capsys.readouterr().err


def test_cache_entry_good_is_used(tmp_path):
    cache.store("stage", "k", {"value": 1})
    assert cache.load("stage", "k") == {"value": 1}


@pytest.mark.parametrize("kind", ["file", "readonly", "entry-is-folder"])
def test_cache_folder_unusable(tmp_path, monkeypatch, kind):
    path = tmp_path / "c"
    if kind == "file":
        path.write_text("x")
    elif kind == "readonly":
        path.mkdir()
        if os.getuid() == 0:
            pytest.skip("root writes into a 0555 folder (the forked non-root cases cover it)")
        os.chmod(path, 0o555)
    else:
        path.mkdir()
        (path / "stage-k.json").mkdir()
    monkeypatch.setenv("MBUILD_CACHE", str(path))
    cache._checked.clear()
    if kind == "entry-is-folder":
        assert cache.load("stage", "k") is None
    else:
        with pytest.raises(MbuildError, match="MBUILD_CACHE"):
            cache.load("stage", "k")


# --- 8. the recipe's graph: linear checks, cycles named -------------------------------------------

def _chain_doc(n: int, cycle: int = 0) -> dict:
    bodies = [{"name": "B0", "group": "pelvis"}]
    for i in range(1, n):
        bodies.append({"name": f"B{i}", "group": "spine", "parent": f"B{i - 1}",
                       "joint": {"name": f"J{i}", "centre": [0, 0.001, 0],
                                 "dofs": [{"name": f"D{i}", "axis": [1, 0, 0], "range": [-10, 10]}]}})
    if cycle:  # the last `cycle` bodies' first one hangs from the last: a loop not reaching the root
        bodies[n - cycle]["parent"] = f"B{n - 1}"
    return {"schema": "mbuild-recipe/1", "name": "chain", "root": {"body": "B0"}, "bodies": bodies}


@pytest.mark.parametrize("n", [10, 1000, 5000])
def test_chain_checks_are_linear(n):
    from mbuild.inputs.recipe import build_model

    t = time.process_time()
    model = build_model(_chain_doc(n), Path("chain.yaml"), None)
    assert len(model.bodies) == n and time.process_time() - t < 0.5 + n * 2e-4


@pytest.mark.parametrize("cycle", [1, 2, 3, 4000])
def test_cycles_named(cycle):
    from mbuild.inputs.recipe import build_model

    t = time.process_time()
    with pytest.raises(MbuildError, match="parent cycle") as e:
        build_model(_chain_doc(5000, cycle), Path("chain.yaml"), None)
    assert time.process_time() - t < 2.0 and len(str(e.value)) <= MbuildError.MAX_LEN + 200


# --- 9. meshes and inertias a broken model carries ------------------------------------------------

def _vtp(points: str, conn: str, offs: str, ptype: str = "Float32") -> bytes:
    return (f'<VTKFile type="PolyData" version="0.1"><PolyData><Piece NumberOfPoints="3" NumberOfPolys="1">'
            f'<Points><DataArray type="{ptype}" NumberOfComponents="3" format="ascii">{points}</DataArray></Points>'
            f'<Polys><DataArray type="Int32" Name="connectivity" format="ascii">{conn}</DataArray>'
            f'<DataArray type="Int32" Name="offsets" format="ascii">{offs}</DataArray></Polys>'
            f'</Piece></PolyData></VTKFile>').encode()


BAD_VTP = {
    "faces-past-points": _vtp("0 0 0 1 0 0 0 1 0", "0 1 7", "3"),
    "negative-index": _vtp("0 0 0 1 0 0 0 1 0", "0 -1 2", "3"),
    "offsets-past-connectivity": _vtp("0 0 0 1 0 0 0 1 0", "0 1 2", "9"),
    "offsets-decreasing": _vtp("0 0 0 1 0 0 0 1 0", "0 1 2", "3 1"),
    "unknown-type": _vtp("0 0 0 1 0 0 0 1 0", "0 1 2", "3", ptype="Float99"),
    "nan-point": _vtp("0 0 0 nan 0 0 0 1 0", "0 1 2", "3"),
    "not-numbers": _vtp("a b c d e f g h i", "0 1 2", "3"),
    "not-polydata": b'<VTKFile type="UnstructuredGrid"/>',
    "no-polys": b'<VTKFile type="PolyData"><PolyData><Piece><Points><DataArray format="ascii">0 0 0'
                b'</DataArray></Points></Piece></PolyData></VTKFile>',
    "bad-base64": b'<VTKFile type="PolyData"><PolyData><Piece><Points><DataArray format="binary">!!!'
                  b'</DataArray></Points></Piece></PolyData></VTKFile>',
    "empty": b"",
}


@pytest.mark.parametrize("kind", list(BAD_VTP))
def test_broken_vtp_is_a_clean_error(tmp_path, kind):
    from mbuild.core.meshes import read_vtp

    f = tmp_path / "bone.vtp"
    f.write_bytes(BAD_VTP[kind])
    with pytest.raises(MbuildError) as e:
        read_vtp(f)
    assert str(f) in str(e.value)


def test_good_vtp_reads(tmp_path):
    from mbuild.core.meshes import read_vtp

    path = tmp_path / "ok.vtp"
    path.write_bytes(_vtp("0 0 0 1 0 0 0 1 0", "0 1 2", "3"))
    pts, faces = read_vtp(path)
    assert pts.shape == (3, 3) and faces.tolist() == [[0, 1, 2]]


@pytest.mark.parametrize("inertia", ["0.01 0.01 -0.001 0 0 0", "0.01 0.002 0.01 0.009 0 0", "0.01 0.01 0 0 0 0",
                                     "1 1e-9 1e-12 0 0 0", "-1 -1 -1 0 0 0"])
def test_repaired_inertia_loads_in_mujoco(tmp_path, synth, inertia):
    """An unphysical inertia is repaired with a margin MuJoCo accepts, even without validation."""
    import mujoco

    bad = _mutate(synth["ball"], tmp_path / "m.osim", "inertia", inertia)
    mb("convert", bad, "--out", tmp_path / "out", "--no-validate").clean(0)
    m = mujoco.MjModel.from_xml_path(str(tmp_path / "out" / "m.xml"))
    w = sorted(m.body_inertia[1])
    assert w[0] > 0 and w[0] + w[1] >= w[2] * (1 + 1e-7)


# --- 10. analyses writing into a part of a build's folder ------------------------------------------

def test_analysis_part_of_a_build_is_recorded_in_its_stamp(tmp_path, built):
    b = copy_built(built, tmp_path / "b")
    owner, snap = outfolder.claim_part(b / "analysis" / "moment_arms", "--out")
    assert owner == b
    (b / "analysis" / "moment_arms").mkdir(parents=True)
    (b / "analysis" / "moment_arms" / "moment_arms.csv").write_text("a,b\n")
    outfolder.finish_part(owner, snap, "analyse moment-arms")
    doc = json.loads((b / STAMP).read_text())
    assert doc["others"]["analysis/moment_arms/moment_arms.csv"][2] == "analyse moment-arms"
    mb("simulate", b, "--seconds", "0.01").ran()  # the build's own files are untouched: still trusted


@pytest.mark.parametrize("case", ["foreign", "file", "link"])
def test_analysis_part_elsewhere_follows_the_contract(tmp_path, case):
    target = tmp_path / "t"
    if case == "foreign":
        _docs(target)
    elif case == "file":
        target.write_text("x")
    else:
        (tmp_path / "real").mkdir()
        target.symlink_to(tmp_path / "real")
    with pytest.raises(MbuildError):
        outfolder.claim_part(target, "--out")


def test_ctrl_c_during_a_build_keeps_the_previous_outputs(tmp_path, arm_dir, built):
    out = copy_built(built, tmp_path / "out")
    before = tree(out)
    doc = yaml.safe_load((arm_dir / "arm.yaml").read_text())
    doc["bodies"][1]["joint"]["centre"][1] -= 0.001
    recipe = arm_dir / "arm-moved.yaml"
    recipe.write_text(yaml.safe_dump(doc, sort_keys=False))
    p = _popen(["build", recipe, "--data", arm_dir / "data", "--out", out, "--poses", "1"],
               {"MBUILD_TEST_PAUSE": "before-swap=60", "MBUILD_CACHE": str(arm_dir / "cache")})
    _wait_for(p, "test-pause: before-swap", limit=120)
    t = time.monotonic()
    p.send_signal(signal.SIGINT)
    p.wait(timeout=10)
    assert time.monotonic() - t < 2.0 and p.returncode == 130
    assert tree(out) == before and not [q for q in tmp_path.iterdir() if ".staging-" in q.name]


# --- 11. a full disk (a small tmpfs, where mounting is allowed) -----------------------------------

@pytest.fixture
def small_disk(tmp_path):
    d = tmp_path / "disk"
    d.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(d)], capture_output=True, text=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {r.stderr.strip()}")
    yield d
    subprocess.run(["umount", "-l", str(d)], capture_output=True)


def _fill(disk: Path, leave: int = 0) -> None:
    """Fill the disk, then give `leave` bytes back."""
    filler = disk / "filler"
    with open(filler, "wb", buffering=0) as f:
        try:
            while True:
                f.write(b"\0" * 1024)
        except OSError:
            pass
    os.truncate(filler, max(0, filler.stat().st_size - leave))


def test_full_disk_keeps_the_previous_output(small_disk, synth):
    out = small_disk / "conv"
    mb("convert", synth["ball"], "--out", out, "--no-validate").clean(0)
    _fill(small_disk, leave=8192)
    before = tree(out)
    res = mb("convert", synth["wrap_cylinder"], "--out", out, "--no-validate")
    res.clean(2, "No space left on device", "free some space", out)
    assert tree(out) == before and not [p for p in small_disk.iterdir() if ".staging-" in p.name]


@pytest.mark.parametrize("command", ["import-osim", "sources-lock"])
def test_full_disk_single_file(small_disk, synth, built, command):
    _fill(small_disk)
    target = small_disk / "out.yaml"
    if command == "import-osim":
        res = mb("import", "osim", synth["ball"], "--out", target)
    else:
        res = mb("sources", "lock", "--manifest", target, "--data", built.parent / "data")
    res.clean(2, "No space left on device")
    assert not target.exists() and sorted(p.name for p in small_disk.iterdir()) == ["filler"]


def test_long_chain_recipe_checks_in_seconds(tmp_path):
    """`mbuild check` on a 2000-body chain: YAML, schema, numbers and graph, all linear."""
    recipe = tiny_recipe(tmp_path)
    doc = yaml.safe_load(recipe.read_text())
    chain = _chain_doc(2000)
    chain["bodies"][0].update(mesh="meshes/Base.stl")
    doc["bodies"], doc["root"] = chain["bodies"], {"body": "B0", "floating": True}
    recipe.write_text(yaml.safe_dump(doc, sort_keys=False))
    t = time.process_time()
    mb("check", recipe, "--data", tmp_path / "data").clean(0, "2000 bodies")
    assert time.process_time() - t < 6.0
