"""Pictures of the built model: the MJCF rendered by MuJoCo offscreen (EGL; Mesa's software
rasteriser needs no GPU) at its `rest` keyframe, standing on the floor, bones and muscle paths
coloured by group. Whole-body lateral and dorsal views, and each limb close up (the camera aimed at
the bounding box of the limb's bones)."""

from __future__ import annotations

import io
import os
from pathlib import Path

import numpy as np

from mbuild.core.files import write_bytes
from mbuild.core.figures import MUSCLE_RGBA, OTHER_MUSCLE_RGBA
from mbuild.apps.simulate import mujoco as sm
from mbuild.engines.mujoco_render import offscreen_renderer

# muscle paths by group (RGBA; core.figures holds the one definition)
GROUP_RGBA, OTHER_RGBA = MUSCLE_RGBA, OTHER_MUSCLE_RGBA
LIMBS = ("forelimb", "hindlimb")
SIDES = {"R": "right", "L": "left"}
# tendons drawn thicker than the model's 0.1 mm so that one is a few pixels wide in a whole-body view
WIDTH_WHOLE, WIDTH_CLOSE = 4e-4, 2e-4
SIZE = (600, 900)  # height, width


def _rgba(group: str):
    return GROUP_RGBA.get(group, OTHER_RGBA)


def _geom_points(m, d, bodies: set[int]) -> np.ndarray:
    """World-frame vertices of the mesh geoms of `bodies` at the current state."""
    import mujoco

    pts = []
    for g in range(m.ngeom):
        if m.geom_type[g] != mujoco.mjtGeom.mjGEOM_MESH or int(m.geom_bodyid[g]) not in bodies:
            continue
        mid = m.geom_dataid[g]
        v = m.mesh_vert[m.mesh_vertadr[mid]:m.mesh_vertadr[mid] + m.mesh_vertnum[mid]]
        pts.append(v @ d.geom_xmat[g].reshape(3, 3).T + d.geom_xpos[g])
    return np.concatenate(pts) if pts else np.zeros((0, 3))


def _aim(cam, m, P: np.ndarray, azimuth: float, elevation: float, margin: float = 1.08) -> None:
    """Free camera looking at the box around P from (azimuth, elevation), far enough that the box's
    extent across the view fits the vertical field of view (the image is wider than tall)."""
    lo, hi = P.min(0), P.max(0)
    cam.lookat[:] = (lo + hi) / 2
    cam.azimuth, cam.elevation = azimuth, elevation
    a, e = np.radians(azimuth), np.radians(elevation)
    fwd = np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])
    right = np.cross(fwd, [0, 0, 1.0])
    right = right / np.linalg.norm(right) if np.linalg.norm(right) > 1e-9 else np.array([0, 1.0, 0])
    up = np.cross(right, fwd)
    Q = P - cam.lookat
    h = SIZE[0] / SIZE[1]
    half = max(np.ptp(Q @ up) / 2, np.ptp(Q @ right) / 2 * h)
    depth = np.ptp(Q @ fwd) / 2
    cam.distance = margin * half / np.tan(np.radians(m.vis.global_.fovy) / 2) + depth


def views(m, d, body_group: dict[str, str]) -> dict[str, tuple]:
    """name -> (body ids, azimuth, elevation, tendon width) of each picture."""
    import mujoco

    ids = {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b): b for b in range(1, m.nbody)}
    bones = set(ids.values())
    # the model's long axis is y (head towards +y) and its right side +x
    out = {"lateral": (bones, 180.0, -12.0, WIDTH_WHOLE), "dorsal": (bones, 180.0, -89.9, WIDTH_WHOLE)}
    for limb in LIMBS:
        for prefix, side in SIDES.items():
            sel = {b for n, b in ids.items() if body_group.get(n) == limb and n.startswith(prefix)}
            if sel:
                out[f"{side}_{limb}"] = (sel, 180.0 if prefix == "R" else 0.0, -15.0, WIDTH_CLOSE)
    return out


def render(folder: Path, out: Path, body_group: dict[str, str], muscle_group: dict[str, str],
           progress=None) -> list[Path]:
    """Write out/render_<view>.png for every view; returns the files written."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    import mujoco
    from PIL import Image

    _, m = sm.load(Path(folder))
    d = sm.start(m, drop=0.0)  # the lowest bone point on the floor
    for t in range(m.ntendon):
        name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_TENDON, t)
        m.tendon_rgba[t] = _rgba(muscle_group.get(name, ""))
    renderer = offscreen_renderer(m, SIZE, folder)
    opt = mujoco.MjvOption()
    opt.flags[mujoco.mjtVisFlag.mjVIS_TENDON] = True
    cam = mujoco.MjvCamera()
    written = []
    plan = views(m, d, body_group)
    try:
        for i, (name, (bodies, az, el, width)) in enumerate(plan.items()):
            m.tendon_width[:] = width
            mujoco.mj_forward(m, d)
            _aim(cam, m, _geom_points(m, d, bodies), az, el)
            renderer.update_scene(d, cam, opt)
            # the sun's shadow map, stretched over the whole floor, speckles it (shadow acne)
            renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
            buf = io.BytesIO()
            Image.fromarray(renderer.render()).save(buf, format="png", optimize=True)
            path = Path(out) / f"render_{name}.png"
            write_bytes(path, buf.getvalue())
            written.append(path)
            if progress:
                progress(i + 1, len(plan), name)
    finally:
        renderer.close()
    return written


def groups_of(model) -> tuple[dict[str, str], dict[str, str]]:
    """(body -> group, muscle -> group) of an mbuild Model."""
    return ({n: b.group for n, b in model.bodies.items()}, {n: mu.group for n, mu in model.muscles.items()})
