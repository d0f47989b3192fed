"""MuJoCo engine for `mbuild simulate`: load `<folder>/<name>.xml`, start from its `rest` keyframe with
the lowest bone point `drop` above the floor, step at the file's own timestep with the muscles'
controls from the excitation, and watch `d.warning` as well as the state: after a bad step MuJoCo
resets the state silently, so a run can be finite and still have failed."""

from __future__ import annotations

import io
import os
import re
import time
from pathlib import Path

import numpy as np

from mbuild.core.errors import MbuildError
from mbuild.core.files import write_bytes
from mbuild.apps.simulate import FELL_HEIGHT, FELL_TILT_DEG, LIMIT_SLACK_DEG, Excitation, Result, model_file
from mbuild.apps.simulate.stand import Stand
from mbuild.engines.mujoco_render import offscreen_renderer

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


def is_floating(m) -> bool:
    import mujoco

    return m.nq >= 7 and m.njnt > 0 and m.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE


def start(m, drop: float | None = 0.02, key: str = "rest"):
    """MjData at keyframe `key` with the lowest bone point `drop` above the floor (None: as the
    keyframe puts it)."""
    import mujoco

    d = mujoco.MjData(m)
    k = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, key)
    if k < 0:
        raise MbuildError(f"the model has no keyframe {key!r}")
    mujoco.mj_resetDataKeyframe(m, d, k)
    if drop is not None and is_floating(m):
        mujoco.mj_kinematics(m, d)
        d.qpos[2] += drop - lowest_geom_point(m, d)
    mujoco.mj_forward(m, d)
    return d


def simulate(folder: Path, seconds: float, excite: str | None = None, log=print, drop: float = 0.02,
             seed: int = 0, frames: Path | None = None, frame_every: float = 0.1, controller: str | None = None,
             trajectory: Path | None = None, **_) -> Result:
    if frames is not None:
        os.environ.setdefault("MUJOCO_GL", "egl")
    import mujoco

    path, m = load(folder)
    m.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_ENERGY
    rest = start(m, drop=None)  # the rest keyframe as it stands: the standing reference
    stand_z = float(rest.qpos[2]) if is_floating(m) else float("nan")
    stand_R = rest.xmat[1].reshape(3, 3).copy() if is_floating(m) else None
    if controller == "stand":
        # from the keyframe as it is: a fresh MjData, as `stand.replay` starts one
        ctl = _stand_controller(m, rest, log)
        d = mujoco.MjData(m)
        d.qpos[:], d.qvel[:] = rest.qpos, rest.qvel
        if m.na:
            d.act[:] = rest.act
    else:
        ctl = None
        d = start(m, drop)
    qpos0, qvel0, act0 = d.qpos.copy(), d.qvel.copy(), d.act.copy()
    names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, i) for i in range(m.nu)]
    rest_ctrl = float(rest.ctrl[0]) if m.nu else 0.0
    exc = Excitation(excite, names, rest=rest_ctrl, seed=seed)
    n = int(round(seconds / m.opt.timestep))
    settle = int(round(SETTLE_S / m.opt.timestep))
    worst, worst_j, finite = 0.0, -1, True
    renderer = _Frames(m, frames, frame_every) if frames is not None else None
    wall = 0.0
    report_every = max(1, n // 10)
    ctrl_rows = np.zeros((n, m.nu))
    watch = _Standing(m, stand_z, stand_R) if is_floating(m) else None
    for k in range(n):
        if m.nu:
            d.ctrl[:] = ctl.ctrl(d) if ctl is not None else exc.at(d.time)
            ctrl_rows[k] = d.ctrl
        t0 = time.perf_counter()
        mujoco.mj_step(m, d)
        wall += time.perf_counter() - t0
        if watch is not None:
            watch.observe(d)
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
    res.extra["excitation"] = ("controller stand" if ctl is not None else excite) or f"off (all muscles at {rest_ctrl:g})"
    if watch is not None and finite:
        steps = k + 1
        res.extra["root height"] = (f"{d.qpos[2] * 1e3:.1f} mm at the end, lowest {watch.z_min * 1e3:.1f} mm "
                                    f"(standing {stand_z * 1e3:.1f} mm)")
        res.extra["tilt"] = f"{watch.tilt_deg(d):.1f} deg at the end, worst {watch.tilt_max:.1f} deg from the standing orientation"
        res.data.update(z_end_m=float(d.qpos[2]), z_min_m=watch.z_min, z_stand_m=stand_z,
                        tilt_end_deg=watch.tilt_deg(d), tilt_max_deg=watch.tilt_max)
        if watch.paws and seconds > 1.0:
            share = watch.paw_share(int(round(1.0 / m.opt.timestep)), steps)
            res.data["paw_contact_share_after_1s"] = share
            res.extra["paw contact"] = ", ".join(f"{p} {v:.0%}" for p, v in share.items()) + " of the steps after 1 s"
        if d.qpos[2] < FELL_HEIGHT * stand_z or watch.tilt_deg(d) > FELL_TILT_DEG:
            res.failures.append(f"fell (root at {d.qpos[2] * 1e3:.1f} mm of {stand_z * 1e3:.1f}, "
                                f"tilted {watch.tilt_deg(d):.0f} deg)")
        if d.ncon == 0:
            res.failures.append("no contact (nothing touches the floor at the end)")
    if res.max_limit_excess_deg > LIMIT_SLACK_DEG:
        res.failures.append(f"limits exceeded ({res.max_limit_excess_deg:.1f} deg beyond {res.worst_joint}'s range)")
    if ctl is not None and finite and watch is not None:
        res.failures += _stand_criteria(res.data, seconds)
    if trajectory is not None:
        buf = io.BytesIO()
        # qpos_end: the state the run ended in, which a replay must reach (bit for bit on one build)
        np.savez_compressed(buf, qpos0=qpos0, qvel0=qvel0, act0=act0, ctrl=ctrl_rows[:k + 1],
                            timestep=m.opt.timestep, model=str(path.name), qpos_end=d.qpos.copy())
        write_bytes(Path(trajectory), buf.getvalue())
        res.extra["trajectory"] = f"{trajectory} ({k + 1} ctrl rows; replay: mbuild.apps.simulate.stand.replay)"
    if renderer is not None:
        res.extra["frames"] = f"{renderer.count} PNG in {frames}"
    return res


class _Frames:
    """PNG frames of the run (lateral view following the root), for a person to look at."""

    def __init__(self, m, folder: Path, every: float, size=(480, 640)):
        import mujoco

        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.renderer = offscreen_renderer(m, size, folder)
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


# the paws: the bodies whose floor contacts count as a paw's (the mouse's; other models have none)
PAWS = {"LF": r"^L(Carpus|MetaCarpus[0-9]+|FPhalange[0-9]+)$", "RF": r"^R(Carpus|MetaCarpus[0-9]+|FPhalange[0-9]+)$",
        "LH": r"^L(Metatarsus[0-9]+|BPhalange[0-9]+)$", "RH": r"^R(Metatarsus[0-9]+|BPhalange[0-9]+)$"}
# issue 16's standing criteria over a run (after 1 s for the contacts)
STAND_HEIGHT = 0.7  # of the standing root height, at every step
STAND_TILT_DEG = 20.0
STAND_CONTACT = 0.8  # share of the steps after 1 s in which each paw touches the floor


def paw_bodies(m) -> dict[str, list[int]]:
    import mujoco

    names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b) or "" for b in range(m.nbody)]
    out = {p: [b for b, n in enumerate(names) if re.search(rx, n)] for p, rx in PAWS.items()}
    return out if all(out.values()) else {}


class _Standing:
    """Root height, tilt from the standing orientation and paw contacts at every step."""

    def __init__(self, m, z_stand: float, R_stand):
        self.m, self.R_stand = m, R_stand
        self.z_min, self.tilt_max = np.inf, 0.0
        self.paws = paw_bodies(m)
        self.of_body = {b: i for i, bs in enumerate(self.paws.values()) for b in bs}
        self.touch: list[np.ndarray] = []

    def tilt_deg(self, d) -> float:
        """How far the root has tipped from its standing orientation: the angle through which its
        turn since then (R R_stand^T, in the world) carries the vertical. A turn about the vertical
        (the mouse changing heading) is no tilt; the whole angle of the turn counted it as one."""
        R = d.xmat[1].reshape(3, 3)
        c = float((R @ self.R_stand.T)[2, 2])
        return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))

    def observe(self, d) -> None:
        self.z_min = min(self.z_min, float(d.qpos[2]))
        self.tilt_max = max(self.tilt_max, self.tilt_deg(d))
        if self.paws:
            t = np.zeros(len(self.paws), bool)
            for i in range(d.ncon):
                c = d.contact[i]
                for g in (c.geom1, c.geom2):
                    k = self.of_body.get(int(self.m.geom_bodyid[g]))
                    if k is not None:
                        t[k] = True
            self.touch.append(t)

    def paw_share(self, after: int, steps: int) -> dict[str, float]:
        T = np.array(self.touch[after:steps]) if len(self.touch) > after else np.zeros((0, len(self.paws)))
        return {p: float(T[:, i].mean()) if len(T) else float("nan") for i, p in enumerate(self.paws)}


def _stand_criteria(data: dict, seconds: float) -> list[str]:
    out = []
    if data["z_min_m"] < STAND_HEIGHT * data["z_stand_m"]:
        out.append(f"did not stand: root down to {data['z_min_m'] * 1e3:.1f} mm, below "
                   f"{STAND_HEIGHT:.0%} of {data['z_stand_m'] * 1e3:.1f}")
    if data["tilt_max_deg"] >= STAND_TILT_DEG:
        out.append(f"did not stand: tilted {data['tilt_max_deg']:.1f} deg (>= {STAND_TILT_DEG:g})")
    for p, v in data.get("paw_contact_share_after_1s", {}).items():
        if seconds > 1.0 and not v >= STAND_CONTACT:
            out.append(f"did not stand: paw {p} on the floor in {v:.0%} of the steps after 1 s")
    return out


def _stand_controller(m, rest, log):
    paws = paw_bodies(m)
    if not paws:
        raise MbuildError("--controller stand: the model has no paws (bodies named like the mouse's)")
    log("mujoco: stand controller: static optimisation at the rest posture")
    ctl = Stand(m, rest, paws)
    log(f"mujoco: stand controller: feed-forward activations sum {ctl.a0.sum():.2f} (max {ctl.a0.max():.2f}), "
        f"balance residual {ctl.residual:.2g} of {ctl.balance_norm:.2g}")
    return ctl
