"""MuJoCo engine for `mbuild simulate`: load `<folder>/<name>.xml`, start from its `rest` keyframe with
the lowest bone point `drop` above the floor, step at the file's own timestep with the muscles'
controls from the excitation, and watch `d.warning` as well as the state: after a bad step MuJoCo
resets the state silently, so a run can be finite and still have failed."""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np

from mbuild.core.errors import MbuildError
from mbuild.apps.simulate import Excitation, Result, model_file

SETTLE_S = 0.05  # limit excursions are counted after this time (the drop's first impact)


def find(folder: Path) -> Path:
    return model_file(folder, ".xml", "MJCF")


def lowest_geom_point(m, d) -> float:
    """z of the lowest mesh vertex at the current (kinematics-updated) state."""
    import mujoco

    low = np.inf
    for g in range(m.ngeom):
        if m.geom_type[g] != mujoco.mjtGeom.mjGEOM_MESH:
            continue
        mid = m.geom_dataid[g]
        v = m.mesh_vert[m.mesh_vertadr[mid]:m.mesh_vertadr[mid] + m.mesh_vertnum[mid]]
        R = d.geom_xmat[g].reshape(3, 3)
        low = min(low, float((v @ R.T + d.geom_xpos[g])[:, 2].min()))
    return low


def warnings(m, d) -> list[str]:
    import mujoco

    out = []
    for i in range(int(mujoco.mjtWarning.mjNWARNING)):
        if d.warning[i].number:
            out.append(f"{mujoco.mjtWarning(i).name} x{d.warning[i].number} (last at DoF {d.warning[i].lastinfo})")
    return out


def limit_excess(m, d) -> tuple[float, int]:
    """Worst excursion beyond a limited hinge's range (rad) and that joint's id."""
    import mujoco

    hinge = np.where((m.jnt_type == mujoco.mjtJoint.mjJNT_HINGE) & (m.jnt_limited == 1))[0]
    if not len(hinge):
        return 0.0, -1
    q = d.qpos[m.jnt_qposadr[hinge]]
    ex = np.maximum(m.jnt_range[hinge, 0] - q, q - m.jnt_range[hinge, 1])
    i = int(np.argmax(ex))
    return float(max(ex[i], 0.0)), int(hinge[i])


def body_speeds(m, d) -> np.ndarray:
    import mujoco

    v = np.zeros(6)
    out = []
    for b in range(1, m.nbody):
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, b, v, 0)
        out.append(np.linalg.norm(v[3:]))
    return np.array(out)


def load(folder: Path):
    import mujoco

    path = find(folder)
    try:
        m = mujoco.MjModel.from_xml_path(str(path))
    except Exception as e:
        raise MbuildError(f"MuJoCo refuses the model: {e}", file=path) from None
    sane(m, path)
    return path, m


MAX_TIMESTEP = 0.01  # s: a muscle model's activation dynamics (~10 ms) need several steps per time constant


def sane(m, path: Path) -> None:
    """MbuildError for a model MuJoCo loads but no run of it means anything: a number that is not
    finite (an edited file), or a timestep outside (0, MAX_TIMESTEP]."""
    if not (0 < m.opt.timestep <= MAX_TIMESTEP):
        raise MbuildError(f"timestep {m.opt.timestep:g} s: expected 0 < timestep <= {MAX_TIMESTEP:g} s", file=path,
                          key="option/@timestep")
    for what in dir(m):  # every real-valued array of the compiled model
        if what.startswith("_"):
            continue
        a = getattr(m, what, None)
        if isinstance(a, np.ndarray) and a.dtype.kind == "f" and a.size and not np.isfinite(a).all():
            raise MbuildError(f"{what}: a number that is not finite (NaN or inf) in the model", file=path)
    if not np.isfinite(m.opt.gravity).all():
        raise MbuildError("gravity is not finite", file=path, key="option/@gravity")


def start(m, drop: float = 0.02, key: str = "rest"):
    """MjData at keyframe `key` with the lowest bone point `drop` above the floor."""
    import mujoco

    d = mujoco.MjData(m)
    k = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, key)
    if k < 0:
        raise MbuildError(f"the model has no keyframe {key!r}")
    mujoco.mj_resetDataKeyframe(m, d, k)
    if m.nq >= 7 and m.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE:
        mujoco.mj_kinematics(m, d)
        d.qpos[2] += drop - lowest_geom_point(m, d)
    mujoco.mj_forward(m, d)
    return d


def simulate(folder: Path, seconds: float, excite: str | None = None, log=print, drop: float = 0.02,
             seed: int = 0, frames: Path | None = None, frame_every: float = 0.1, **_) -> Result:
    if frames is not None:
        os.environ.setdefault("MUJOCO_GL", "egl")
    import mujoco

    path, m = load(folder)
    m.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_ENERGY
    d = start(m, drop)
    names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, i) for i in range(m.nu)]
    rest_ctrl = float(d.ctrl[0]) if m.nu else 0.0
    exc = Excitation(excite, names, rest=rest_ctrl, seed=seed)
    n = int(round(seconds / m.opt.timestep))
    settle = int(round(SETTLE_S / m.opt.timestep))
    worst, worst_j, finite = 0.0, -1, True
    renderer = _Frames(m, frames, frame_every) if frames is not None else None
    wall = 0.0
    report_every = max(1, n // 10)
    for k in range(n):
        if m.nu:
            d.ctrl[:] = exc.at(d.time)
        t0 = time.perf_counter()
        mujoco.mj_step(m, d)
        wall += time.perf_counter() - t0
        if not (np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all()):
            finite = False
            break
        if k >= settle:
            ex, j = limit_excess(m, d)
            if ex > worst:
                worst, worst_j = ex, j
        if renderer is not None:
            renderer.maybe(d)
        if (k + 1) % report_every == 0:
            log(f"mujoco: {d.time:.2f}/{seconds:g} s")
        if d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number:
            break  # MuJoCo has reset the state: what follows is not this run any more
    ke = float(d.energy[1]) if finite else float("nan")
    speeds = body_speeds(m, d) if finite else np.array([np.nan])
    res = Result(engine="mujoco", model=str(path), seconds=float(d.time), timestep=float(m.opt.timestep),
                 steps=k + 1 if n else 0, wall_s=wall, finite=finite, warnings=warnings(m, d),
                 max_limit_excess_deg=float(np.degrees(worst)),
                 worst_joint=mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, worst_j) if worst_j >= 0 else "",
                 contacts=int(d.ncon), kinetic_energy_J=ke, mean_link_speed_m_s=float(np.mean(speeds)))
    res.extra["excitation"] = excite or f"off (all muscles at {rest_ctrl:g})"
    if m.nq >= 7:
        res.extra["root height"] = f"{d.qpos[2] * 1e3:.1f} mm at the end"
    if renderer is not None:
        res.extra["frames"] = f"{renderer.count} PNG in {frames}"
    return res


class _Frames:
    """PNG frames of the run (lateral view following the root), for a person to look at."""

    def __init__(self, m, folder: Path, every: float, size=(480, 640)):
        import mujoco

        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.renderer = mujoco.Renderer(m, *size)
        self.cam = mujoco.MjvCamera()
        self.cam.azimuth, self.cam.elevation, self.cam.distance = 0.0, -15.0, 0.25
        self.every, self.next, self.count = every, 0.0, 0

    def maybe(self, d) -> None:
        if d.time + 1e-12 < self.next:
            return
        from PIL import Image

        self.cam.lookat[:] = d.qpos[:3]
        self.renderer.update_scene(d, self.cam)
        Image.fromarray(self.renderer.render()).save(self.folder / f"frame_{self.count:04d}.png")
        self.count += 1
        self.next += self.every
