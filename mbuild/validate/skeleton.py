"""Checks of the skeleton against the paper: counts, ranges beside Table 1, mass, length, inertias."""

from __future__ import annotations

import math
import re

import numpy as np
import yaml

from mbuild.core import meshes
from mbuild.core.kinematics import Kinematics
from mbuild.core.model import Model
from mbuild.inputs.sources import TABLES



def paper_facts() -> dict:
    return yaml.safe_load((TABLES / "paper.yaml").read_text())


def counts(model: Model) -> dict:
    joints = model.ordered_joints()
    return {
        "bones": len(model.bones()),
        "bodies": len(model.bodies),
        "revolute_dofs": sum(len(j.dofs) for j in joints),
        "fixed_joints": sum(1 for j in joints if j.fixed),
        # the paper counts each DoF of a multi-DoF joint as a joint (as its SDF does)
        "joints": sum(len(j.dofs) for j in joints) + sum(1 for j in joints if j.fixed),
    }


def ranges_vs_table1(model: Model) -> list[dict]:
    rows = yaml.safe_load((TABLES / "table1.yaml").read_text())["rows"]
    out = []
    for d in model.dofs():
        lo, hi = math.degrees(d.lower), math.degrees(d.upper)
        row = next((r for r in rows if re.fullmatch(r["dof"], d.name)), None)
        entry = {"dof": d.name, "model": [round(lo, 6), round(hi, 6)]}
        if row is None:
            entry.update(table1=None, status="not in Table 1")
        else:
            t_lo, t_hi = row["range"]
            entry["table1"] = [t_lo, t_hi]
            entry["row"] = row["dof"]
            if t_lo == t_hi:
                entry["status"] = "Table 1 typo (empty range)"
            elif abs(lo - t_lo) < 1e-6 and abs(hi - t_hi) < 1e-6:
                entry["status"] = "match"
            else:
                entry["status"] = "differs"
        out.append(entry)
    return out


def collinear_dofs(model: Model) -> list[tuple[str, str]]:
    """Consecutive DoFs of one joint about the same axis: together they span one direction only."""
    pairs = []
    for j in model.ordered_joints():
        for a, b in zip(j.dofs, j.dofs[1:]):
            if abs(abs(float(np.dot(a.axis, b.axis))) - 1.0) < 1e-9:
                pairs.append((a.name, b.name))
    return pairs


def inertia_checks(model: Model) -> dict:
    bad_pd, bad_triangle = [], []
    for b in model.bones():
        ev = np.linalg.eigvalsh(b.inertial.inertia)
        if ev.min() <= 0:
            bad_pd.append(b.name)
        a, c, e = np.sort(ev)
        if a + c < e * (1 - 1e-12):
            bad_triangle.append(b.name)
    return {"not_positive_definite": bad_pd, "triangle_inequality_violated": bad_triangle}


def nose_to_tail(model: Model, pose: np.ndarray) -> dict:
    """Distance from the nose tip (the head vertex farthest forward along the body axis at the zero
    pose) to the tail tip (the last tail bone's vertex farthest back), in the given pose."""
    tail = [b.name for b in model.bones() if b.group == "tail"]
    tip_body = tail[-1] if tail else None
    head = next((b.name for b in model.bones() if b.group == "head"), None)
    if head is None or tip_body is None:
        return {}
    kin = Kinematics(model)
    zero = np.zeros(len(kin.dof_names))
    R0, p0 = kin.forward(zero)
    ih, it = kin.index[head], kin.index[tip_body]
    vh = meshes.load(model.bodies[head].mesh.path, model.bodies[head].mesh.scale).vertices
    vt = meshes.load(model.bodies[tip_body].mesh.path, model.bodies[tip_body].mesh.scale).vertices
    wh = vh @ R0[0, ih].T + p0[0, ih]
    wt = vt @ R0[0, it].T + p0[0, it]
    axis = wh.mean(0) - wt.mean(0)
    axis /= np.linalg.norm(axis)
    nose, tip = vh[np.argmax(wh @ axis)], vt[np.argmin(wt @ axis)]
    out = {}
    for label, q in (("zero_pose", zero), ("pose", pose)):
        a = kin.transform_points(q, head, nose[None])[0, 0]
        b = kin.transform_points(q, tip_body, tip[None])[0, 0]
        out[label] = float(np.linalg.norm(a - b))
    return out


def mesh_report(model: Model) -> list[dict]:
    return [{"body": b.name, "mesh": b.mesh.key,
             **meshes.sanity(meshes.load(b.mesh.path, b.mesh.scale), meshes.convex_hull(b.mesh.path, b.mesh.scale))}
            for b in model.bones()]
