"""Cross-simulator agreement of the muscles: for every muscle, every DoF it spans, and poses across
that DoF's range (others at zero), l_mt and the moment arm from mbuild, OpenSim and MuJoCo; and the
isometric fibre length and force at full activation against OpenSim's muscle.

Sign conventions: mbuild reports dl/dq (the paper's eq. 2); OpenSim's computeMomentArm returns
-dl/dq; MuJoCo's ten_J row is dl/dqvel, which for a hinge is dl/dq."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mbuild.core import muscle as hill
from mbuild.core.kinematics import Kinematics, MusclePaths, span, sweep
from mbuild.core.model import Model
from mbuild.engines.opensim import quiet_opensim


def cases(model: Model, n: int, wrapped: bool = False):
    """(muscle, DoF, sweep poses) of the polyline muscles, or with `wrapped` of the muscles that wrap
    (mbuild's polyline is not their path: they are compared OpenSim against MuJoCo, `compare`)."""
    sweeps: dict[str, np.ndarray] = {}
    for m in model.muscles.values():
        if bool(m.wraps) != wrapped:
            continue
        for dof in span(model, m):
            if dof not in sweeps:
                sweeps[dof] = sweep(model, dof, n)
            yield m, dof, sweeps[dof]


def mbuild_values(model: Model, n: int) -> dict:
    kin = Kinematics(model)
    names = model.dof_names()
    out = {}
    for m, dof, Q in cases(model, n):
        L, dL = MusclePaths(kin, [m]).lengths_and_derivatives(Q)
        lm, cos_a = hill.fibre_geometry(L[:, 0], m.l_opt, m.l_slack, m.pennation)
        force = hill.tendon_force(1.0, L[:, 0], 0.0, m.f_max, m.l_opt, m.l_slack, m.pennation,
                                  curves=hill.OPENSIM_CURVES)
        out[m.name, dof] = {"length": L[:, 0], "dl_dq": dL[:, 0, names.index(dof)], "fibre": lm, "force": force}
    return out


def opensim_values(path: Path, model: Model, n: int, wrapped: bool = False) -> dict:
    osim = quiet_opensim()
    om = osim.Model(str(path))
    state = om.initSystem()
    coords = om.getCoordinateSet()
    # the file's default state is the rest pose; the sweeps hold every other DoF at zero
    for i in range(coords.getSize()):
        coords.get(i).setValue(state, 0.0, False)
    muscles = om.getMuscles()
    # one realisation per pose serves every muscle across that DoF (a sweep depends on the DoF only)
    by_dof: dict[str, list] = {}
    out = {}
    for m, dof, _ in cases(model, n, wrapped):
        by_dof.setdefault(dof, []).append((m.name, muscles.get(m.name)))
        out[m.name, dof] = {"length": [], "dl_dq": [], "fibre": [], "force": []}
        muscles.get(m.name).setActivation(state, 1.0)
    names = model.dof_names()
    for dof, group in by_dof.items():
        c = coords.get(dof)
        for q in sweep(model, dof, n)[:, names.index(dof)]:
            c.setValue(state, float(q), False)
            om.realizeDynamics(state)
            for name, mu in group:
                v = out[name, dof]
                v["length"].append(mu.getGeometryPath().getLength(state))
                v["fibre"].append(mu.getFiberLength(state))
                v["force"].append(mu.getTendonForce(state))
            for name, mu in group:  # the moment-arm solver works on a copy of the state
                out[name, dof]["dl_dq"].append(-mu.getGeometryPath().computeMomentArm(state, c))
        c.setValue(state, 0.0, False)
    return {key: {k: np.array(x) for k, x in v.items()} for key, v in out.items()}


def mujoco_values(path: Path, model: Model, n: int, wrapped: bool = False) -> dict:
    import mujoco

    mm = mujoco.MjModel.from_xml_path(str(path))
    d = mujoco.MjData(mm)
    by_dof: dict[str, list] = {}
    out = {}
    for m, dof, _ in cases(model, n, wrapped):
        by_dof.setdefault(dof, []).append(m.name)
        out[m.name, dof] = {"length": [], "dl_dq": []}
    names = model.dof_names()
    for dof, group in by_dof.items():
        j = mm.joint(dof)
        tendons = [mm.tendon(name).id for name in group]
        for q in sweep(model, dof, n)[:, names.index(dof)]:
            d.qpos[:] = mm.qpos0
            d.qpos[j.qposadr[0]] = q
            mujoco.mj_kinematics(mm, d)
            mujoco.mj_comPos(mm, d)
            mujoco.mj_tendon(mm, d)
            for name, t in zip(group, tendons):
                out[name, dof]["length"].append(d.ten_length[t])
                out[name, dof]["dl_dq"].append(tendon_jacobian(mm, d, t)[j.dofadr[0]])
    return {key: {k: np.array(x) for k, x in v.items()} for key, v in out.items()}


def tendon_jacobian(mm, d, t: int) -> np.ndarray:
    """Row t of ten_J as a dense (nv,) array, whether MuJoCo stores it dense or sparse."""
    J = np.asarray(d.ten_J)
    if J.ndim == 2:
        return J[t]
    # MuJoCo 3.3+ keeps the sparsity pattern in the model, older ones in the data
    src = mm if hasattr(mm, "ten_J_rowadr") else d
    adr, nnz = src.ten_J_rowadr[t], src.ten_J_rownnz[t]
    row = np.zeros(mm.nv)
    row[src.ten_J_colind[adr: adr + nnz]] = J[adr: adr + nnz]
    return row


def compare(model: Model, files: dict[str, Path], n: int = 11) -> dict:
    ref = mbuild_values(model, n)
    out = {"muscles": len(model.muscles), "pairs": len(ref), "poses_per_dof": n, "engines": {}}
    engines = {"opensim": (opensim_values, "osim"), "mujoco": (mujoco_values, "mjcf")}
    for engine, (fn, fmt) in engines.items():
        vals = fn(files[fmt], model, n)
        worst = {"length_m": (0.0, None), "moment_arm_m": (0.0, None)}
        if engine == "opensim":
            worst.update({"fibre_length_rel": (0.0, None), "force_rel": (0.0, None)})
        for key, v in vals.items():
            r = ref[key]
            errs = {"length_m": np.abs(v["length"] - r["length"]).max(),
                    "moment_arm_m": np.abs(v["dl_dq"] - r["dl_dq"]).max()}
            if "fibre" in v:
                errs["fibre_length_rel"] = (np.abs(v["fibre"] - r["fibre"]) / r["fibre"]).max()
                scale = np.maximum(np.abs(r["force"]), 1e-3 * model.muscles[key[0]].f_max)
                errs["force_rel"] = (np.abs(v["force"] - r["force"]) / scale).max()
            for k, e in errs.items():
                if e >= worst[k][0]:
                    worst[k] = (float(e), f"{key[0]} / {key[1]}")
        out["engines"][engine] = {k: {"max": e, "where": w} for k, (e, w) in worst.items()}
    if any(m.wraps for m in model.muscles.values()):
        out["wrapped"] = compare_wrapped(model, files, n)
    return out


def compare_wrapped(model: Model, files: dict[str, Path], n: int = 11) -> dict:
    """Natively wrapped muscles, OpenSim (the .osim's wrap objects) beside MuJoCo (wrapping geoms):
    per muscle x DoF the moment-arm RMS difference against the bar max(5 % of OpenSim's peak,
    0.1 mm), and the largest l_mt difference."""
    osim = opensim_values(files["osim"], model, n, wrapped=True)
    mj = mujoco_values(files["mjcf"], model, n, wrapped=True)
    pairs = {}
    for key, o in osim.items():
        ma_o, ma_m = -o["dl_dq"], -mj[key]["dl_dq"]
        bar = max(0.05 * float(np.abs(ma_o).max()), 1e-4)
        rms = float(np.sqrt(np.mean((ma_m - ma_o) ** 2)))
        pairs[f"{key[0]} / {key[1]}"] = {"opensim_moment_arm_m": ma_o.tolist(), "mujoco_moment_arm_m": ma_m.tolist(),
                                         "rms_m": rms, "bar_m": bar, "within": rms <= bar,
                                         "max_length_m": float(np.abs(mj[key]["length"] - o["length"]).max())}
    return {"pairs": len(pairs), "within": sum(p["within"] for p in pairs.values()), "by_pair": pairs}
