"""`mbuild view BUILD`: the built MJCF in MuJoCo's interactive (passive) viewer at its rest keyframe,
muscles drawn and coloured by group (forelimb orange, hindlimb blue, as in the report's renders).
Where there is no display (no $DISPLAY or $WAYLAND_DISPLAY: a server, CI, a container) the viewer
cannot open a window: the command says so and renders the same scene offscreen to a PNG instead."""

from __future__ import annotations

import io
import os
import time
from pathlib import Path

from mbuild.apps.api import load
from mbuild.apps.render import SIZE, WIDTH_WHOLE, _aim, _geom_points, _rgba
from mbuild.core.errors import MbuildError
from mbuild.core.files import write_bytes
from mbuild.engines.mujoco_render import offscreen_renderer


SOFTWARE = "mbuild view"  # in the PNG's metadata: the mark that lets a later run replace the file


def _ours(path: Path) -> bool:
    from PIL import Image

    try:
        with Image.open(path) as im:
            return im.format == "PNG" and im.info.get("Software") == SOFTWARE
    except Exception:
        return False


def has_display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def _colour(m, build) -> None:
    """Tendons coloured by their muscle's group and drawn a few pixels wide (the files' own are grey
    and 0.1 mm)."""
    for t in range(m.ntendon):
        m.tendon_rgba[t] = _rgba(build.groups.get(m.tendon(t).name, ""))
    m.tendon_width[:] = WIDTH_WHOLE


def view(folder: Path, png: Path | None = None, run: bool = False, log=print) -> Path | None:
    """Open the viewer (returns None when it is closed), or, with no display, write the PNG and
    return its path. `run` steps the physics in real time with the muscles at their resting
    excitation; otherwise the model stays at its rest pose (drag it with the mouse in the viewer)."""
    build = load(folder)
    display = has_display()
    if not display:
        os.environ.setdefault("MUJOCO_GL", "egl")  # before MuJoCo is first imported
    import mujoco

    m, d = build.mujoco()
    _colour(m, build)
    if display:
        import mujoco.viewer

        log(f"{build.mjcf}: {len(build.muscles)} muscles (forelimb orange, hindlimb blue); close the window to quit")
        with mujoco.viewer.launch_passive(m, d) as v:
            v.opt.flags[mujoco.mjtVisFlag.mjVIS_TENDON] = True
            start = time.perf_counter()
            while v.is_running():
                if run:
                    while d.time < time.perf_counter() - start:
                        mujoco.mj_step(m, d)
                else:
                    mujoco.mj_forward(m, d)
                v.sync()
                time.sleep(1 / 60)
        return None
    out = Path(png) if png else Path(f"{build.name}-view.png")
    if out.exists() and not _ours(out):
        raise MbuildError("exists and was not written by `mbuild view`: not replacing it (pass --png PATH)", file=out)
    log("no display ($DISPLAY is not set): MuJoCo's viewer needs a window, so here is a picture instead; "
        "on a desktop, `mbuild view` opens the interactive viewer")
    from PIL import Image, PngImagePlugin

    renderer = offscreen_renderer(m, SIZE, folder)
    try:
        opt = mujoco.MjvOption()
        opt.flags[mujoco.mjtVisFlag.mjVIS_TENDON] = True
        cam = mujoco.MjvCamera()
        # the whole body from the right side, slightly above (the model's head is at +y, its right +x)
        _aim(cam, m, _geom_points(m, d, set(range(1, m.nbody))), 180.0, -12.0)
        renderer.update_scene(d, cam, opt)
        renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
        buf = io.BytesIO()
        info = PngImagePlugin.PngInfo()
        info.add_text("Software", SOFTWARE)
        Image.fromarray(renderer.render()).save(buf, format="png", optimize=True, pnginfo=info)
    finally:
        renderer.close()
    write_bytes(out, buf.getvalue())
    log(f"wrote {out} ({SIZE[1]}x{SIZE[0]} px, lateral view at the rest pose)")
    return out
