"""The picture strip of a track: the fitted model rendered by MuJoCo offscreen (EGL) at a few frames
of the clip, with the tracked keypoints (red) and the model's markers (green) drawn into the scene,
each frame seen from the side of the animal's heading; written as one PNG strip."""

from __future__ import annotations

import io
import os
from pathlib import Path

import numpy as np

from mbuild.apps.render import _aim, _geom_points
from mbuild.core.files import write_bytes
from mbuild.engines.mujoco_render import offscreen_renderer

SIZE = (360, 480)  # height, width of each frame


def strip(xml: Path, Q: np.ndarray, Y: np.ndarray, P: np.ndarray, frames: list[int], labels: list[str],
          out: Path) -> Path:
    os.environ.setdefault("MUJOCO_GL", "egl")
    import mujoco
    from PIL import Image

    m = mujoco.MjModel.from_xml_path(str(xml))
    d = mujoco.MjData(m)
    renderer = offscreen_renderer(m, SIZE, xml)
    cam = mujoco.MjvCamera()
    bones = set(range(1, m.nbody))
    tiles = []
    try:
        for f in frames:
            d.qpos[:] = Q[f]
            mujoco.mj_forward(m, d)
            heading = d.xmat[1].reshape(3, 3)[:, 1]  # the root's cranial axis in the world
            az = float(np.degrees(np.arctan2(heading[1], heading[0]))) - 90.0  # look at its right side
            _aim(cam, m, np.vstack([_geom_points(m, d, bones), Y[f]]), az, -15.0)
            renderer.update_scene(d, cam)
            renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
            scn = renderer.scene
            for pts, rgba, r in ((Y[f], (0.9, 0.1, 0.1, 1.0), 1.2e-3), (P[f], (0.1, 0.8, 0.2, 1.0), 0.8e-3)):
                for p in pts:
                    if scn.ngeom >= scn.maxgeom or not np.isfinite(p).all():
                        continue
                    mujoco.mjv_initGeom(scn.geoms[scn.ngeom], int(mujoco.mjtGeom.mjGEOM_SPHERE), np.array([r, 0, 0]),
                                        p, np.eye(3).ravel(), np.array(rgba, np.float32))
                    scn.ngeom += 1
            tiles.append(renderer.render().copy())
    finally:
        renderer.close()
    img = Image.fromarray(np.concatenate(tiles, axis=1))
    buf = io.BytesIO()
    img.save(buf, format="png", optimize=True)
    write_bytes(out, buf.getvalue())
    return out
