"""URDF back end (pybullet): a link per bone, multi-DoF joints as chains of revolute joints through
interim links. The root floats (pybullet's free base) unless the model fixes it to a `world` link.
Ligament-like limit springs cannot be said in URDF: the hard <limit> is written and the springs go to
the pybullet runtime's sidecar.

With the recipe's `simulation.pybullet.merge_fixed`, a body attached by a fixed joint is no link of
its own: its meshes (with their origin) and its inertia (parallel-axis theorem) join its parent's
link, so welded bodies cost no pybullet link (pybullet 3.2.7 answers no state query on a multibody of
128 links or more). `link_frames` says where each body sits in the link that carries it.
`joint_damping` and `min_inertia` there add <dynamics damping> and a floor on each link's principal
moments of inertia."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from lxml import etree
from scipy.spatial.transform import Rotation

from mbuild.core.kinematics import peak_moments
from mbuild.core.links import link_frames, merges_fixed  # noqa: F401 (link_frames: also the checks' name here)
from mbuild.core.model import UNIT_SPHERE, Model
from mbuild.backends.xmlfmt import INTERIM_INERTIA, INTERIM_MASS, interim_name, num, sub, vec, write


def _inertial(link, mass, com, inertia):
    el = sub(link, "inertial")
    sub(el, "origin", xyz=vec(com), rpy="0.0 0.0 0.0")
    sub(el, "mass", value=num(mass))
    I = np.asarray(inertia)
    sub(el, "inertia", ixx=num(I[0, 0]), ixy=num(I[0, 1]), ixz=num(I[0, 2]),
        iyy=num(I[1, 1]), iyz=num(I[1, 2]), izz=num(I[2, 2]))


def _origin(el, xyz, R):
    rpy = Rotation.from_matrix(R).as_euler("xyz") if not np.allclose(R, np.eye(3)) else np.zeros(3)
    sub(el, "origin", xyz=vec(xyz), rpy=vec(rpy))


BONE_RGBA = "0.89 0.85 0.76 1"  # the MJCF's bone colour


def _meshes(link, name, body, xyz=np.zeros(3), R=np.eye(3), mesh_dir="meshes"):
    for kind in ("visual", "collision"):
        el = sub(link, kind, name=f"{name}_{kind}")
        _origin(el, xyz, R)
        sub(sub(el, "geometry"), "mesh", filename=f"{mesh_dir}/{body.mesh.filename}",
            scale=vec([body.mesh.scale] * 3))
        if kind == "visual":  # defined inline, so a link copied alone (`cut`) keeps its colour
            sub(sub(el, "material", name="bone"), "color", rgba=BONE_RGBA)


def _shapes(link, model: Model, body: str, xyz=np.zeros(3), R=np.eye(3), mesh_dir="meshes"):
    """The body's display shapes (a reference model's Brick, Cylinder, ...) as visuals of the link
    that carries it (at `R`, `xyz` in it); an ellipsoid is the unit sphere mesh scaled."""
    for v in model.visual_shapes:
        if v.body != body:
            continue
        el = sub(link, "visual", name=f"{v.name}_visual")
        _origin(el, R @ v.position + xyz, R @ v.rotation)
        geo = sub(el, "geometry")
        if v.kind == "box":
            sub(geo, "box", size=vec(2 * np.asarray(v.size)))
        elif v.kind == "cylinder":
            sub(geo, "cylinder", radius=num(v.size[0]), length=num(2 * v.size[1]))
        elif v.kind == "sphere":
            sub(geo, "sphere", radius=num(v.size[0]))
        else:
            sub(geo, "mesh", filename=f"{mesh_dir}/{UNIT_SPHERE}", scale=vec(v.size))
        sub(sub(el, "material", name=f"{v.name}_colour"), "color", rgba=vec(v.rgba))


def _floor_inertia(I: np.ndarray, floor: float) -> np.ndarray:
    """I with its principal moments raised to at least `floor` (same principal axes)."""
    if not floor:
        return I
    w, V = np.linalg.eigh(0.5 * (I + I.T))
    return (V * np.maximum(w, floor)) @ V.T


def _link(robot, name, body=None, mesh_dir="meshes", min_inertia=0.0, model: Model | None = None):
    link = sub(robot, "link", name=name)
    if body is not None and body.inertial is not None:
        _inertial(link, body.inertial.mass, body.inertial.com, _floor_inertia(body.inertial.inertia, min_inertia))
    else:
        _inertial(link, INTERIM_MASS, np.zeros(3), _floor_inertia(np.eye(3) * INTERIM_INERTIA, min_inertia))
    if body is not None and body.mesh is not None:
        _meshes(link, name, body, mesh_dir=mesh_dir)
    if model is not None:
        _shapes(link, model, name, mesh_dir=mesh_dir)
    return link


def _coupling(j, model: Model, name: str) -> None:
    """A linear coupling as URDF's <mimic>; higher degrees cannot be said in URDF (the joint then
    moves on its own there, as the report says)."""
    c = model.couplings.get(name)
    if c is not None and c.driver is not None and len(c.coefs) <= 2:
        coefs = list(c.coefs) + [0.0] * (2 - len(c.coefs))
        sub(j, "mimic", joint=c.driver, multiplier=num(coefs[1]), offset=num(coefs[0]))


def _joint(robot, name, jtype, parent, child, xyz, rpy, axis=None, dof=None, damping=None, effort=0.0):
    j = sub(robot, "joint", name=name, type=jtype)
    sub(j, "origin", xyz=vec(xyz), rpy=vec(rpy))
    sub(j, "parent", link=parent)
    sub(j, "child", link=child)
    if axis is not None:
        sub(j, "axis", xyz=vec(axis))
        # effort and velocity are required by URDF. The muscles, not motors, actuate this model: the
        # effort is their maximal moment about the DoF (core.kinematics.peak_moments; N m, N for a
        # slide), 0 where no muscle crosses it (an unactuated joint)
        sub(j, "limit", lower=num(dof.lower), upper=num(dof.upper), effort=num(float(f"{effort:.6g}")), velocity="100.0")
        if damping is not None:
            sub(j, "dynamics", damping=num(damping), friction="0.0")
    return j


def _merged_inertial(parts) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass, com and inertia about the com (link axes) of bodies given as (inertial, R, p) in one frame."""
    M = sum(i.mass for i, _, _ in parts)
    coms = [R @ i.com + p for i, R, p in parts]
    c = sum(i.mass * x for (i, _, _), x in zip(parts, coms)) / M
    I = np.zeros((3, 3))
    for (i, R, _), x in zip(parts, coms):
        d = x - c
        I += R @ i.inertia @ R.T + i.mass * (d @ d * np.eye(3) - np.outer(d, d))
    return M, c, I


def export(model: Model, path: Path) -> None:
    pyb = model.simulation.get("pybullet", {})
    merge = merges_fixed(model)
    damping = pyb.get("joint_damping")
    min_inertia = float(pyb.get("min_inertia", 0.0) or 0.0)
    frames = link_frames(model, merge)
    efforts = peak_moments(model) if model.muscles else {}
    robot = etree.Element("robot", name=model.name)
    if not model.floating:
        sub(robot, "link", name="world")
        _joint(robot, f"{model.root}_fixed", "fixed", "world", model.root, np.zeros(3), np.zeros(3))
    carried: dict[str, list[str]] = {}
    for name in model.order():
        carried.setdefault(frames[name][0], []).append(name)
    for name in model.order():
        body = model.bodies[name]
        if frames[name][0] == name:
            if len(carried[name]) == 1:
                _link(robot, name, body, min_inertia=min_inertia, model=model)
            else:
                link = sub(robot, "link", name=name)
                parts = [(model.bodies[b].inertial, frames[b][1], frames[b][2]) for b in carried[name]
                         if model.bodies[b].inertial is not None]
                if parts:
                    M, c, I = _merged_inertial(parts)
                    _inertial(link, M, c, _floor_inertia(I, min_inertia))
                else:
                    _inertial(link, INTERIM_MASS, np.zeros(3), _floor_inertia(np.eye(3) * INTERIM_INERTIA, min_inertia))
                for b in carried[name]:
                    if model.bodies[b].mesh is not None:
                        _meshes(link, b, model.bodies[b], frames[b][2], frames[b][1])
                    _shapes(link, model, b, frames[b][2], frames[b][1])
        if name == model.root:
            continue
        j = model.joints[name]
        if j.fixed and merge:
            continue
        # the joint frame in the frame of the link that carries the parent body
        parent_link, Rl, pl = frames[j.parent]
        if parent_link == j.parent:
            xyz, Rj = j.position, j.rotation
        else:
            xyz, Rj = pl + Rl @ j.position, Rl @ j.rotation
        rpy = Rotation.from_matrix(Rj).as_euler("xyz") if not np.allclose(Rj, np.eye(3)) else np.zeros(3)
        if j.fixed:
            _joint(robot, j.name, "fixed", parent_link, name, xyz, rpy)
            continue
        parent = parent_link
        # URDF turns a joint about its child link's origin: with a child offset frame the DoFs act on a
        # massless link at the joint frame, and the body hangs from it by the inverse offset
        offset = np.any(j.child_position) or not np.array_equal(j.child_rotation, np.eye(3))
        for k, dof in enumerate(j.dofs):
            last = k == len(j.dofs) - 1
            child = name if last and not offset else interim_name(name, k)
            if child != name:
                _link(robot, child, min_inertia=min_inertia)
            first = k == 0
            el = _joint(robot, dof.name, "prismatic" if dof.kind == "slide" else "revolute", parent, child,
                        xyz if first else np.zeros(3), rpy if first else np.zeros(3), dof.axis, dof, damping,
                        efforts.get(dof.name, 0.0))
            if model.couplings:
                _coupling(el, model, dof.name)
            parent = child
        if offset:
            Rc = j.child_rotation.T
            rpy = Rotation.from_matrix(Rc).as_euler("xyz") if not np.allclose(Rc, np.eye(3)) else np.zeros(3)
            _joint(robot, f"{j.name}_child_offset", "fixed", parent, name, -Rc @ j.child_position, rpy)
    write(robot, path, comment=f"generated by mbuild from recipe '{model.name}'; do not edit")


def cut(path: Path, keep: set[str], name: str) -> bytes:
    """The URDF reduced to the links in `keep` (which must hold each kept link's parent chain, or be
    a base) and the joints between them, with mesh paths made absolute so it loads from anywhere."""
    robot = etree.parse(str(path)).getroot()
    out = etree.Element("robot", name=name)
    root = Path(path).resolve().parent
    for link in robot.findall("link"):
        if link.get("name") in keep:
            el = etree.fromstring(etree.tostring(link))
            for mesh in el.iter("mesh"):
                mesh.set("filename", str(root / mesh.get("filename")))
            out.append(el)
    for j in robot.findall("joint"):
        if j.find("child").get("link") in keep and j.find("parent").get("link") in keep:
            out.append(etree.fromstring(etree.tostring(j)))
    return etree.tostring(out, pretty_print=True, xml_declaration=True, encoding="UTF-8")


def parent_links(path: Path) -> dict[str, str]:
    """child link -> parent link of every joint of the URDF."""
    robot = etree.parse(str(path)).getroot()
    return {j.find("child").get("link"): j.find("parent").get("link") for j in robot.findall("joint")}


def subtree(path: Path, base: str, branch: str) -> bytes:
    """The URDF cut down to `base` (made the root) and everything below its child `branch`: a part of
    the model that pybullet can query (fewer than 128 links)."""
    parents = parent_links(path)
    if parents.get(branch) != base:
        raise ValueError(f"{branch!r} is not a child link of {base!r} in {path}")

    def below(link):
        while link in parents:
            if link == branch:
                return True
            link = parents[link]
        return False

    keep = {base} | {link for link in parents if below(link)}
    robot_name = etree.parse(str(path)).getroot().get("name")
    return cut(path, keep, f"{robot_name}_{branch}")
