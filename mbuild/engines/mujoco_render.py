"""MuJoCo's offscreen renderer, for the pictures (renders, the viewer's PNG, the track strip, simulate's
frames). mujoco is imported inside the function: MuJoCo picks its GL platform (MUJOCO_GL) when it is
first imported, so importing this module must not import it."""

from __future__ import annotations

from mbuild.core.errors import MbuildError


def offscreen_renderer(m, size: tuple[int, int], file=None):
    """mujoco.Renderer of `size` (height, width) for model m, its offscreen buffer grown to fit; a
    platform without offscreen GL is an MbuildError that says how to get it (Mesa's EGL)."""
    m.vis.global_.offheight = max(m.vis.global_.offheight, size[0])
    m.vis.global_.offwidth = max(m.vis.global_.offwidth, size[1])
    import mujoco  # here, not above: the caller sets MUJOCO_GL before mujoco is first imported

    try:
        return mujoco.Renderer(m, *size)
    except Exception as e:  # noqa: BLE001 (any failure of the GL platform)
        raise MbuildError(f"MuJoCo cannot render offscreen ({type(e).__name__}: {e}); install Mesa's EGL "
                          "(`make render-deps`, or apt-get install libegl1 libegl-mesa0) and set MUJOCO_GL=egl",
                          file=None if file is None else str(file)) from None
