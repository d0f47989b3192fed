"""mbuild as a package the field installs: a wheel built from a clean copy of the checkout, installed
(not editable) into a fresh venv, builds the mouse from another folder, finds its own tables and
schemas, caches to the user's cache folder, and its API and Gymnasium environment work there.

By default the venv is new for every run and sees the test's own environment's packages through a
`.pth` line (after its own site-packages: mbuild itself comes from the wheel alone, the editable
checkout's finder is not loaded), so pip resolves the wheel's dependencies against them without
downloading (`pip check` checks them): a few seconds instead of the two minutes a full dependency
install takes. MBUILD_PACKAGE_VENV=full installs every dependency into a venv kept in the user's cache
folder ($XDG_CACHE_HOME/mbuild/test-package-venv), as a user's `pip install` gets them; any other
value names such a venv."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import REPO

pytestmark = pytest.mark.slow


def _copy_checkout(dest: Path) -> Path:
    """The files a clone of this checkout would hold (tracked, plus new files not ignored), links kept."""
    res = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"], cwd=REPO,
                         capture_output=True, check=True)
    for rel in sorted({p for p in res.stdout.decode().split("\0") if p}):
        src, out = REPO / rel, dest / rel
        if not (src.is_file() or src.is_symlink()):
            continue  # deleted in the working tree
        out.parent.mkdir(parents=True, exist_ok=True)
        if src.is_symlink():
            out.symlink_to(os.readlink(src))
        else:
            shutil.copy2(src, out)
    return dest


def _clean_env(**extra) -> dict:
    """The environment without this checkout on the path (PYTHONPATH) or mbuild's own settings."""
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "MBUILD_DATA", "MBUILD_CACHE")}
    return {**env, **extra}


def _run(cmd, **kw):
    kw.setdefault("env", _clean_env())
    res = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, **kw)
    assert res.returncode == 0, f"{cmd}\n{res.stdout[-3000:]}\n{res.stderr[-3000:]}"
    return res


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """(venv python, clone): the wheel of a clean copy, installed into a fresh venv."""
    tmp = tmp_path_factory.mktemp("package")
    clone = _copy_checkout(tmp / "clone")
    t0 = time.perf_counter()
    # built as pip builds a user's `pip install <clone>`: in an isolated environment with setuptools
    _run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "-w", tmp / "dist",
          clone], cwd=tmp)
    wheel = next((tmp / "dist").glob("mbuild-*.whl"))
    t1 = time.perf_counter()
    where = os.environ.get("MBUILD_PACKAGE_VENV")
    cache = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "mbuild" / "test-package-venv"
    venv = tmp / "venv" if not where else cache if where == "full" else Path(where)
    py = venv / "bin" / "python"
    if not py.exists():
        _run([sys.executable, "-m", "venv", venv])
    if not where:  # the dependencies as this environment has them (a path line: no .pth inside is run)
        purelib = subprocess.run([py, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                                 capture_output=True, text=True, check=True).stdout.strip()
        import sysconfig

        Path(purelib, "zz_test_dependencies.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    _run([py, "-m", "pip", "install", "--quiet", "--force-reinstall", "--no-deps", wheel])
    _run([py, "-m", "pip", "install", "--quiet", wheel])  # the dependencies, as a user's `pip install` gets them
    _run([py, "-m", "pip", "check"])
    print(f"\nwheel built in {t1 - t0:.0f} s, installed with its dependencies in {time.perf_counter() - t1:.0f} s")
    return py, clone


def test_wheel_holds_the_package_data(installed):
    py, _ = installed
    code = ("import mbuild.inputs.sources as s, mbuild, pathlib; from importlib import resources; "
            "print(s.CHECKOUT); print(pathlib.Path(mbuild.__file__).parent); "
            "print(all(p.is_file() for p in [s.MANIFEST, s.LANDMARKS, *(s.TABLES / f for f in "
            "('paper.yaml', 'table1.yaml', 'table2.yaml'))]))")
    out = _run([py, "-c", code], cwd="/").stdout.split()
    assert out[0] == "None" and "site-packages" in out[1] and out[2] == "True", out


def test_installed_mbuild_builds_from_another_folder(installed, data_root, tmp_path):
    """`mbuild build <clone>/recipes/mouse.yaml --data DATA --out X` from an unrelated folder writes the
    model, caches to $XDG_CACHE_HOME/mbuild/stages (nothing into the clone or site-packages), and the
    result loads, steps and passes gymnasium's check_env in that venv."""
    py, clone = installed
    mbuild_exe = py.parent / "mbuild"
    work, out = tmp_path / "elsewhere", tmp_path / "out" / "mouse"
    work.mkdir()
    env = _clean_env()
    # a private XDG cache, seeded with the user's stage results when there are any: the cache key holds
    # mbuild's code and the sources, so a reused entry is the one this code would compute
    xdg = tmp_path / "xdg-cache"
    user_cache = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "mbuild" / "stages"
    if user_cache.is_dir():
        shutil.copytree(user_cache, xdg / "mbuild" / "stages")
    env.update(XDG_CACHE_HOME=str(xdg), XDG_CONFIG_HOME=str(tmp_path / "xdg-config"), MUJOCO_GL="egl")
    t0 = time.perf_counter()
    res = _run([mbuild_exe, "build", clone / "recipes" / "mouse.yaml", "--data", data_root, "--out", out],
               cwd=work, env=env)
    print(f"build from another folder: {time.perf_counter() - t0:.0f} s")
    assert "pybullet build time" not in res.stdout + res.stderr
    for f in ("mouse.xml", "mouse.urdf", "mouse.osim", "mouse.muscles.yaml", "report/validation.md"):
        assert (out / f).is_file(), f
    assert list((xdg / "mbuild" / "stages").glob("*.json")), "no stage result in the user's cache folder"
    # (clone/build/ holds setuptools' build of the wheel, nothing of mbuild's)
    assert not (clone / "build" / ".cache").exists() and not list(py.parents[1].rglob(".cache"))
    assert not list(work.iterdir()), "the build wrote into the folder it was run from"
    code = f"""
import gymnasium, mujoco, mbuild
from gymnasium.utils.env_checker import check_env
b = mbuild.load({str(out)!r})
m, d = b.mujoco()
d.ctrl[:] = 0.2
for _ in range(100):
    mujoco.mj_step(m, d)
assert int(d.warning.number.sum()) == 0 and abs(d.time - 100 * m.opt.timestep) < 1e-12
env = gymnasium.make("mbuild/Mouse-v0", build={str(out)!r})
check_env(env.unwrapped, skip_render_check=True)
print("ok", mujoco.__version__, len(b.muscles))
"""
    res = _run([py, "-W", "ignore", "-c", code], cwd=work, env=env)
    assert res.stdout.split()[0] == "ok", res.stdout


def test_no_data_root_is_a_clear_error(installed, tmp_path):
    """Installed, with no --data, no $MBUILD_DATA, no config file and a recipe outside any checkout
    beside shared/data: exit 2 naming the ways to set it."""
    py, clone = installed
    recipes = tmp_path / "recipes"
    shutil.copytree(clone / "recipes", recipes)
    (tmp_path / "sources").mkdir()
    shutil.copy(clone / "mbuild" / "data" / "manifest.yaml", tmp_path / "sources" / "manifest.yaml")
    env = _clean_env(XDG_CONFIG_HOME=str(tmp_path / "cfg"), XDG_CACHE_HOME=str(tmp_path / "cache"))
    res = subprocess.run([py.parent / "mbuild", "build", recipes / "mouse.yaml", "--out", tmp_path / "o"], cwd=tmp_path,
                         env=env, capture_output=True, text=True)
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert "data root not found" in res.stderr and "--data" in res.stderr and "config.toml" in res.stderr
    # the config file's `data` is the third way
    (tmp_path / "cfg" / "mbuild").mkdir(parents=True)
    (tmp_path / "cfg" / "mbuild" / "config.toml").write_text(f'data = "{tmp_path / "nowhere"}"\n')
    res = subprocess.run([py.parent / "mbuild", "check", recipes / "mouse.yaml"], cwd=tmp_path, env=env,
                         capture_output=True, text=True)
    assert res.returncode == 2 and "config.toml" in res.stderr and "nowhere" in res.stderr
