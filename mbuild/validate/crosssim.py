"""Cross-simulator agreement: every bone's frame relative to the root, for the same poses, from
mbuild's kinematics, pybullet (URDF), MuJoCo (MJCF) and OpenSim (.osim)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mbuild.core.kinematics import Kinematics
from mbuild.core.model import Model
from mbuild.core.simtk import mat33, vec3
from mbuild.engines.opensim import quiet_opensim
from mbuild.inputs.osim_forces import body_named
from mbuild.engines.pybullet import quiet_pybullet
from mbuild.backends.urdf import cut, parent_links
from mbuild.core.links import link_frames


def _relative(R: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Frames (P, B, ...) re-expressed in frame 0 (the root)."""
    R0t = np.swapaxes(R[:, :1], -1, -2)
    return R0t @ R, np.einsum("pbij,pbj->pbi", np.broadcast_to(R0t, R.shape), p - p[:, :1])


def _quat_xyzw_to_matrix(q) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.from_quat(q).as_matrix()


def mbuild_frames(model: Model, bodies: list[str], Q: np.ndarray):
    kin = Kinematics(model)
    R, p = kin.forward(Q)
    idx = [kin.index[b] for b in bodies]
    return _relative(R[:, idx], p[:, idx])


# pybullet 3.2.7 answers no state query (getLinkState, getJointState, getBasePositionAndOrientation)
# on a multibody of 128 links or more (links besides the base, i.e. getNumJoints, fixed-joint links
# included, a floating base not counted: measured), and the mouse's URDF has 225. The check therefore
# cuts such a URDF into sub-trees of fewer links, each the union of root-to-bone paths, and asks
# pybullet about each; a URDF within the limit (mouse-pybullet) is queried whole.
PYBULLET_MAX_LINKS = 127


def urdf_subtrees(urdf: Path, bodies: list[str], max_links: int = PYBULLET_MAX_LINKS) -> list[bytes]:
    """The URDF cut into documents of at most `max_links` non-base links that together hold `bodies`."""
    parents = parent_links(urdf)
    roots = set(parents.values()) - set(parents)

    def path(link):
        out = []
        while link in parents:
            out.append(link)
            link = parents[link]
        return out

    groups, current = [], set()
    for b in bodies:
        need = current | set(path(b))
        if len(need) > max_links and current:
            groups.append(current)
            need = set(path(b))
        current = need
    groups.append(current)
    return [cut(urdf, group | roots, Path(urdf).stem) for group in groups]


def urdf_link_count(urdf: Path) -> int:
    """Links of the URDF's multibody besides its base (pybullet's getNumJoints): one per <joint>."""
    from lxml import etree

    return len(etree.parse(str(urdf)).getroot().findall("joint"))


def pybullet_frames(urdf: Path, bodies: list[str], dof_names: list[str], Q: np.ndarray,
                    link_of: dict | None = None):
    """Frames of `bodies` relative to the first, from pybullet. `link_of` (mbuild.backends.urdf.link_frames)
    maps a body merged into another URDF link to (link, R, p): its frame is the link's frame times that
    fixed offset. A URDF of fewer than 128 links is queried whole, a larger one in sub-trees."""
    import tempfile

    pb = quiet_pybullet()  # without its banner on stderr

    P, B = len(Q), len(bodies)
    R = np.empty((P, B, 3, 3))
    p = np.empty((P, B, 3))
    link_of = link_of or {}
    carrier = {b: link_of.get(b, (b, np.eye(3), np.zeros(3))) for b in bodies}
    columns: dict[str, list[int]] = {}  # URDF link -> the body columns it carries
    for i, b in enumerate(bodies):
        columns.setdefault(carrier[b][0], []).append(i)
    dof_col = {n: i for i, n in enumerate(dof_names)}
    client = pb.connect(pb.DIRECT)
    raw = []  # (pose, link, position, quaternion), turned into matrices in one go at the end

    def put(k, link, pos, Rm):
        for c in columns.get(link, []):
            _, Ro, po = carrier[bodies[c]]
            p[k, c] = pos + Rm @ po
            R[k, c] = Rm @ Ro

    try:
        with tempfile.TemporaryDirectory() as tmp:
            links_needed = list(dict.fromkeys(carrier[b][0] for b in bodies))
            if urdf_link_count(urdf) <= PYBULLET_MAX_LINKS:
                parts = [Path(urdf)]
            else:
                parts = []
                for g, doc in enumerate(urdf_subtrees(urdf, links_needed)):
                    sub_urdf = Path(tmp) / f"part{g}.urdf"
                    sub_urdf.write_bytes(doc)
                    parts.append(sub_urdf)
            for sub_urdf in parts:
                uid = pb.loadURDF(str(sub_urdf), useFixedBase=True, flags=pb.URDF_USE_INERTIA_FROM_FILE,
                                  physicsClientId=client)
                joints, links = [], {}
                for i in range(pb.getNumJoints(uid, physicsClientId=client)):
                    info = pb.getJointInfo(uid, i, physicsClientId=client)
                    if info[1].decode() in dof_col:
                        joints.append((i, dof_col[info[1].decode()]))
                    if info[12].decode() in columns:
                        links[i] = info[12].decode()
                base = pb.getBodyInfo(uid, physicsClientId=client)[0].decode()
                # the base's reported pose is its inertial frame; the link frame is recovered from it
                dyn = pb.getDynamicsInfo(uid, -1, physicsClientId=client)
                com_p, com_q = pb.getBasePositionAndOrientation(uid, physicsClientId=client)
                inv_p, inv_q = pb.invertTransform(dyn[3], dyn[4])
                base_p, base_q = pb.multiplyTransforms(com_p, com_q, inv_p, inv_q)
                # one call per pose for all joints and one for all links (per-joint calls cost 0.3 ms each)
                joint_ids, link_ids = [i for i, _ in joints], list(links)
                for k, q in enumerate(Q):
                    if joint_ids:
                        pb.resetJointStatesMultiDof(uid, joint_ids, [[float(q[c])] for _, c in joints],
                                                    physicsClientId=client)
                    if base in columns:
                        raw.append((k, base, base_p, base_q))
                    states = pb.getLinkStates(uid, link_ids, computeForwardKinematics=1,
                                              physicsClientId=client) if link_ids else []
                    raw.extend((k, name, s[4], s[5]) for name, s in zip(links.values(), states))
                pb.removeBody(uid, physicsClientId=client)
    finally:
        pb.disconnect(client)
    if raw:
        for (k, link, pos, _), Rm in zip(raw, _quat_xyzw_to_matrix([r[3] for r in raw])):
            put(k, link, np.array(pos), Rm)
    return _relative(R, p)


def mujoco_frames(xml: Path, bodies: list[str], dof_names: list[str], Q: np.ndarray):
    import mujoco

    m = mujoco.MjModel.from_xml_path(str(xml))
    d = mujoco.MjData(m)
    adr = np.array([m.joint(n).qposadr[0] for n in dof_names])
    ids = [m.body(b).id for b in bodies]
    P, B = len(Q), len(bodies)
    R = np.empty((P, B, 3, 3))
    p = np.empty((P, B, 3))
    for k, q in enumerate(Q):
        d.qpos[:] = m.qpos0
        d.qpos[adr] = q
        mujoco.mj_kinematics(m, d)
        R[k] = d.xmat[ids].reshape(B, 3, 3)
        p[k] = d.xpos[ids]
    return _relative(R, p)


def opensim_frames(osim_path: Path, bodies: list[str], dof_names: list[str], Q: np.ndarray):
    opensim = quiet_opensim()
    m = opensim.Model(str(osim_path))
    state = m.initSystem()
    coords = [m.getCoordinateSet().get(n) for n in dof_names]
    bs = [body_named(opensim, m, b) for b in bodies]  # a Body in <components> too
    P, B = len(Q), len(bodies)
    R = np.empty((P, B, 3, 3))
    p = np.empty((P, B, 3))
    for k, q in enumerate(Q):
        for c, v in zip(coords, q):
            c.setValue(state, float(v), False)
        m.realizePosition(state)
        for b_i, body in enumerate(bs):
            T = body.getTransformInGround(state)
            pos, rot = T.p(), T.R()
            p[k, b_i] = vec3(pos)
            R[k, b_i] = mat33(rot)
    return _relative(R, p)


def rotation_angle(Ra: np.ndarray, Rb: np.ndarray) -> np.ndarray:
    """Angle of Ra^T Rb, accurate for tiny angles (arccos of the trace is not)."""
    diff = np.linalg.norm(Ra - Rb, axis=(-2, -1))
    return 2.0 * np.arcsin(np.clip(diff / np.sqrt(8.0), 0.0, 1.0))


def compare(model: Model, files: dict[str, Path], n_poses: int = 50, seed: int = 0) -> dict:
    """Worst position (m) and orientation (rad) differences of every engine against mbuild."""
    bodies = [model.root] + [b.name for b in model.bones() if b.name != model.root]
    names = model.dof_names()
    Q = model.random_poses(n_poses, seed)
    ref_R, ref_p = mbuild_frames(model, bodies, Q)
    engines = {"pybullet": (pybullet_frames, "urdf"), "mujoco": (mujoco_frames, "mjcf"),
               "opensim": (opensim_frames, "osim")}
    out = {"poses": n_poses, "bodies": len(bodies), "engines": {}}
    for engine, (fn, fmt) in engines.items():
        if fmt not in files:
            continue
        if engine == "pybullet":
            R, p = fn(files[fmt], bodies, names, Q, link_of=link_frames(model))
        else:
            R, p = fn(files[fmt], bodies, names, Q)
        dp = np.linalg.norm(p - ref_p, axis=-1)
        dr = rotation_angle(R, ref_R)
        worst = np.unravel_index(np.argmax(dp), dp.shape)
        out["engines"][engine] = {
            "max_position_error_m": float(dp.max()),
            "max_orientation_error_rad": float(dr.max()),
            "worst_body": bodies[worst[1]],
        }
    return out
