"""Native wrapping, checked: an OpenSim model read by mbuild, exported to MJCF (wrapping geoms with
side sites) and .osim (wrap objects), and the wrapped muscles' l_mt and moment arms compared over
sweeps of each unlocked coordinate they span (others at zero): the original model in OpenSim vs the
exported .osim in OpenSim vs the MJCF in MuJoCo.

    python examples/wrapping_check.py MODEL.osim [--out DIR] [--json FILE]

Bar per muscle x coordinate: RMS <= max(5 % of OpenSim's peak |moment arm|, 0.1 mm)."""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from mbuild.backends import mjcf, osim  # noqa: E402
from mbuild.inputs import osim_read  # noqa: E402
from mbuild.stages import wrapfit as wrapping  # noqa: E402
from mbuild.core.model import Joint  # noqa: E402


def reframe(model):
    """The same model with every body's frame moved to its joint's child frame (child offsets become
    the identity): the back ends on this branch ignore child offset frames. Lengths and moment arms
    do not depend on the body frames; meshes are dropped (they stay in the old frames)."""
    for name, j in list(model.joints.items()):
        Rc, pc = np.asarray(j.child_rotation, float), np.asarray(j.child_position, float)
        if not np.any(pc) and np.array_equal(Rc, np.eye(3)):
            continue

        def new(x):
            return Rc.T @ (np.asarray(x, float) - pc)

        for m in model.muscles.values():
            for w in m.waypoints:
                if w.body == name:
                    w.point = new(w.point)
        for w in model.wrap_objects.values():
            if w.body == name:
                w.position, w.rotation = new(w.position), Rc.T @ w.rotation
        for mk in model.markers.values():
            if mk.body == name:
                mk.point = new(mk.point)
        b = model.bodies[name]
        if b.inertial is not None:
            b.inertial.com = new(b.inertial.com)
            b.inertial.inertia = Rc.T @ b.inertial.inertia @ Rc
        b.mesh = None
        for c in model.joints.values():
            if c.parent == name:
                c.position, c.rotation = new(c.position), Rc.T @ c.rotation
        model.joints[name] = Joint(j.name, j.parent, j.child, j.position, j.rotation, j.dofs)
    return model


def simulable(model):
    """What MuJoCo needs to load the model and that does not change a path: valid
    inertias (Charles's foot's is not positive definite) and a finite limit time constant (the reader sets no limit
    stiffness)."""
    for b in model.bodies.values():
        if b.inertial is not None:
            b.inertial.inertia = np.eye(3) * max(np.trace(b.inertial.inertia) / 3, 1e-12)
            b.inertial.mass = max(b.inertial.mass, 1e-6)
    model.simulation = {**model.simulation, "mujoco": {"limit_solref": [0.02, 1.0]}}
    return model


def opensim_curves(path, model, muscles, Q, tags, h=3e-3):
    """OpenSim's l_mt, computeMomentArm, and -dl/dq of its own l_mt by central differences (step h:
    a wrapped length is solved to a tolerance, so smaller steps return its noise)."""
    ref = wrapping.Reference(path, model)
    gps = [ref.m.getMuscles().get(m).getGeometryPath() for m in muscles]
    L = np.empty((len(Q), len(muscles)))
    MA = np.empty((len(Q), len(muscles)))
    FD = np.empty((len(Q), len(muscles)))
    for r, q in enumerate(Q):
        ref.pose(q)
        for k, gp in enumerate(gps):
            L[r, k] = gp.getLength(ref.s)
            MA[r, k] = gp.computeMomentArm(ref.s, ref.coords[tags[r]])
        ends = []
        for sgn in (1, -1):
            x = np.array(q, float)
            x[tags[r]] += sgn * h
            ref.pose(x)
            ends.append([gp.getLength(ref.s) for gp in gps])
        FD[r] = -(np.array(ends[0]) - np.array(ends[1])) / (2 * h)
    return L, MA, FD


def mujoco_curves(xml, model, muscles, Q, tags):
    import mujoco

    m = mujoco.MjModel.from_xml_path(str(xml))
    d = mujoco.MjData(m)
    jid = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in model.dof_names()]
    qadr, vadr = m.jnt_qposadr[jid], m.jnt_dofadr[jid]
    tid = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_TENDON, n) for n in muscles]
    L = np.empty((len(Q), len(muscles)))
    MA = np.empty((len(Q), len(muscles)))
    for r, q in enumerate(Q):
        d.qpos[:] = m.qpos0
        d.qpos[qadr] = q
        mujoco.mj_fwdPosition(m, d)
        L[r] = d.ten_length[tid]
        # moment arm -dl/dq by central differences: independent of how the plan measured it
        h = 1e-7
        for sgn in (1, -1):
            d.qpos[:] = m.qpos0
            d.qpos[qadr] = q
            d.qpos[qadr[tags[r]]] += sgn * h
            mujoco.mj_fwdPosition(m, d)
            if sgn == 1:
                up = d.ten_length[tid].copy()
        MA[r] = -(up - d.ten_length[tid]) / (2 * h)
    return L, MA


def check(path: Path, out: Path, n: int = 21) -> dict:
    t0 = time.perf_counter()
    model = simulable(reframe(osim_read.read(path, warn=lambda s: None)))
    muscles = [m for m in model.muscles.values() if m.wraps]
    plan = wrapping.plan(model, say=print)
    t_plan = time.perf_counter() - t0
    out.mkdir(parents=True, exist_ok=True)
    stem = path.stem
    mjcf.export(model, out / f"{stem}.xml", wrap_plan=plan)
    osim.export(model, out / f"{stem}.osim")
    Q, tags, rows = wrapping._sweeps(model, muscles, n)
    names = [m.name for m in muscles]
    Lo, MAo, FDo = opensim_curves(path, model, names, Q, tags)
    Le, MAe, _ = opensim_curves(out / f"{stem}.osim", model, names, Q, tags)
    Lm, MAm = mujoco_curves(out / f"{stem}.xml", model, names, Q, tags)
    dof_names = model.dof_names()
    pairs = []
    for k, m in enumerate(muscles):
        for t in sorted(set(tags[rows[m.name]].tolist())):
            sel = rows[m.name][tags[rows[m.name]] == t]
            peak = float(np.max(np.abs(MAo[sel, k])))
            bar = max(0.05 * peak, 1e-4)
            rms = float(np.sqrt(np.mean((MAm[sel, k] - MAo[sel, k]) ** 2)))
            rms_fd = float(np.sqrt(np.mean((MAm[sel, k] - FDo[sel, k]) ** 2)))
            self_rms = float(np.sqrt(np.mean((MAo[sel, k] - FDo[sel, k]) ** 2)))
            pairs.append({"muscle": m.name, "dof": dof_names[t], "peak_mm": 1e3 * peak, "bar_mm": 1e3 * bar,
                          "mujoco_rms_mm": 1e3 * rms, "within": rms <= bar,
                          # against the derivative of OpenSim's own l_mt, and how far computeMomentArm
                          # is from that derivative
                          "mujoco_vs_opensim_dl_rms_mm": 1e3 * rms_fd, "within_vs_dl": rms_fd <= bar,
                          "opensim_self_rms_mm": 1e3 * self_rms,
                          "mujoco_max_dl_mm": 1e3 * float(np.max(np.abs(Lm[sel, k] - Lo[sel, k]))),
                          "osim_export_max_dma_m": float(np.max(np.abs(MAe[sel, k] - MAo[sel, k]))),
                          "osim_export_max_dl_m": float(np.max(np.abs(Le[sel, k] - Lo[sel, k]))),
                          "opensim_jump_mm": 1e3 * plan.report[m.name]["pairs"][dof_names[t]]["opensim_jump_m"]})
    within = sum(p["within"] for p in pairs)
    res = {"model": str(path), "wrapped_muscles": len(muscles), "pairs": len(pairs), "within": within,
           "within_vs_dl": sum(p["within_vs_dl"] for p in pairs),
           "plan_seconds": t_plan, "max_osim_export_dma_m": max(p["osim_export_max_dma_m"] for p in pairs),
           "max_osim_export_dl_m": max(p["osim_export_max_dl_m"] for p in pairs),
           "worst": sorted(pairs, key=lambda p: -p["mujoco_rms_mm"] / p["bar_mm"])[:10], "all": pairs,
           "choices": {k: v["choices"] for k, v in plan.report.items() if k != "summary"}}
    return res


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("osim", type=Path)
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--json", type=Path, default=None)
    a = ap.parse_args()
    out = a.out or Path(tempfile.mkdtemp())
    res = check(a.osim, out)
    print(f"{res['model']}: {res['within']}/{res['pairs']} muscle x coordinate pairs within the bar "
          f"({res['wrapped_muscles']} wrapped muscles, plan {res['plan_seconds']:.1f} s)")
    print(f"against -dl/dq of OpenSim's own l_mt (central differences) instead of computeMomentArm: "
          f"{res['within_vs_dl']}/{res['pairs']} within the bar")
    print(f"exported .osim vs original: max |d moment arm| {res['max_osim_export_dma_m']:.2e} m, "
          f"max |d l_mt| {res['max_osim_export_dl_m']:.2e} m")
    print("worst (MuJoCo vs original OpenSim):")
    for p in res["worst"]:
        print(f"  {p['muscle']:12s} {p['dof']:22s} rms {p['mujoco_rms_mm']:.3f} mm  bar {p['bar_mm']:.3f} mm  "
              f"peak {p['peak_mm']:.3f} mm  max dl {p['mujoco_max_dl_mm']:.3f} mm  "
              f"OpenSim's own l_mt jump {p['opensim_jump_mm']:.3f} mm; vs OpenSim -dl/dq rms "
              f"{p['mujoco_vs_opensim_dl_rms_mm']:.3f} mm; computeMomentArm vs -dl/dq rms {p['opensim_self_rms_mm']:.3f} mm")
    if a.json:
        a.json.write_text(json.dumps(res, indent=1, default=float))


if __name__ == "__main__":
    main()
