"""Which sign of each limb DoF is flexion, abduction, supination... read off the bones, not the names.

A DoF's name says which plane it moves in (flexion, adduction, rotation, supination, inversion); it
does not say which way +q goes, and the SDF's sign conventions differ from joint to joint (the knee's
range is negative). So the direction of +q is measured on the skeleton at the rest pose, in the
body's anatomical frame, and named by the textbook definition of each function:

* body frame: cranial = from the hip centres' midpoint to the shoulder centres'; right = from the
  left hip (and shoulder) centre to the right one, made normal to cranial; dorsal = right x cranial.
  A limb's side is the sign of its proximal joint centre on `right` (from the geometry, not the name).
* hip, shoulder flexion: +q turns the limb's bone forwards (its angular velocity along `right` is
  positive: a bone hanging ventrally swings cranially). For the shoulder this is the human (ISB)
  convention, flexion = protraction; veterinary texts call protraction of a quadruped's shoulder
  extension.
* knee, elbow flexion: +q closes the angle between the two long bones (hip-knee-ankle,
  shoulder-elbow-wrist centres) -> flexion; opens it -> extension.
* ankle flexion: +q closes the angle knee-ankle-toe (the toes rise towards the shin) -> dorsiflexion.
* wrist flexion: +q moves the fingertips towards the palm -> (palmar) flexion. The palm's normal is
  built from the forearm's bones: radial = from the ulna's distal quarter to the radius's, normal to
  the forearm's axis f (elbow -> wrist); palmar = side * (radial x f) (right forearm pronated, palm
  down, radius medial: radial x forwards = down).
* hip, shoulder adduction: +q moves the distal joint centre (knee, elbow) away from the sagittal plane
  -> abduction. Ankle adduction: the toes away from it -> abduction.
* wrist adduction: +q moves the fingertips towards the radius -> abduction (radial deviation);
  towards the ulna -> adduction (ulnar deviation).
* elbow supination: +q turns the radius about the forearm's axis f with side * (w . f) > 0 ->
  supination (a right forearm supinates clockwise seen from the elbow: the palm turns up).
* hip, shoulder rotation: side * (w . f) < 0 with f along the bone (hip -> knee, shoulder -> elbow)
  -> internal rotation (the bone's front turns towards the midline).
* ankle inversion: side * (w . f) > 0 with f along the foot (ankle -> toe) -> inversion (the sole
  turns towards the midline).

Every measure is returned with its value; a DoF whose measure is too small to tell the sign (below
MIN_MARGIN: it barely moves as its name says, e.g. an axis collinear with another DoF's) keeps
"+"/"-" names with a note saying why, instead of a guess. DoFs outside the limbs (spine, tail, digits,
scapula) keep names from their DoF names ("flexion +" / "flexion -"), flagged `derived: False`."""

from __future__ import annotations

import numpy as np

from mbuild.core import meshes
from mbuild.core.kinematics import Kinematics
from mbuild.core.model import Model

# the smallest |cosine| (or lever-normalised rate) that decides a sign: below it the DoF moves the
# landmark less than a third as much as a rotation normal to the bone would: it is mostly another motion
MIN_MARGIN = 0.3
STEP = 1e-4  # rad, central differences of landmark positions

# landmarks per side: bodies whose joint centre is the point (the child's joint sits at the bone's end)
LANDMARKS = {"hip": "Femur", "knee": "Tibia", "ankle": "Tarsus", "toe": "BPhalange3",
             "shoulder": "Humerus", "elbow": "Ulna", "wrist": "Carpus", "fingertip": "FPhalange3"}

OPPOSITE = {"flexion": "extension", "adduction": "abduction", "supination": "pronation",
            "inversion": "eversion", "rotation": "rotation"}


def joint_of(dof: str) -> tuple[str, str]:
    """(joint, kind) of a DoF name without its side: 'RKnee_flexion' -> ('Knee', 'flexion')."""
    joint, _, kind = dof.partition("_")
    if joint[:1] in "RL" and joint[1:2].isupper():
        joint = joint[1:]
    return joint, kind


class Skeleton:
    """Landmark positions and DoF axes at a pose, in the root frame."""

    def __init__(self, model: Model, q: np.ndarray):
        self.model, self.q = model, np.asarray(q, float)
        self.kin = Kinematics(model)
        self.names = model.dof_names()
        R, p, self.axes, _ = self.kin.forward(self.q, dof_axes=True)
        self.R, self.p = R[0], p[0]
        self.axes = self.axes[0]

    def centre(self, body: str, q=None) -> np.ndarray:
        if q is None:
            return self.p[self.kin.index[body]]
        return self.kin.forward(q)[1][0, self.kin.index[body]]

    def rate(self, body: str, dof: str) -> np.ndarray:
        """d(centre of body)/dq at the pose (central difference; couplings follow)."""
        k = self.names.index(dof)
        qp, qm = self.q.copy(), self.q.copy()
        qp[k] += STEP
        qm[k] -= STEP
        return (self.centre(body, qp) - self.centre(body, qm)) / (2 * STEP)

    def vertices(self, body: str) -> np.ndarray:
        b = self.model.bodies[body]
        v = meshes.load(b.mesh.path, b.mesh.scale).vertices
        i = self.kin.index[body]
        return v @ self.R[i].T + self.p[i]


def body_frame(sk: Skeleton) -> dict[str, np.ndarray]:
    c = {f"{s}{k}": sk.centre(f"{s}{b}") for s in "RL" for k, b in (("hip", "Femur"), ("shoulder", "Humerus"))}
    cranial = (c["Rshoulder"] + c["Lshoulder"] - c["Rhip"] - c["Lhip"]) / 2
    cranial /= np.linalg.norm(cranial)
    right = c["Rhip"] - c["Lhip"] + c["Rshoulder"] - c["Lshoulder"]
    right -= cranial * (right @ cranial)
    right /= np.linalg.norm(right)
    mid = (c["Rhip"] + c["Lhip"]) / 2
    return {"cranial": cranial, "right": right, "dorsal": np.cross(right, cranial), "midline": mid}


def _unit(v):
    n = np.linalg.norm(v)
    return v / n if n > 0 else v


def _angle_rate(sk, a, b, c, dof):
    """d/dq of the angle a-b-c (b the vertex), normalised by the bones' lengths (rad/rad)."""
    k = sk.names.index(dof)

    def angle(q):
        P = sk.kin.forward(q)[1][0]
        u = P[sk.kin.index[a]] - P[sk.kin.index[b]]
        v = P[sk.kin.index[c]] - P[sk.kin.index[b]]
        return np.arccos(np.clip(_unit(u) @ _unit(v), -1, 1))

    qp, qm = sk.q.copy(), sk.q.copy()
    qp[k] += STEP
    qm[k] -= STEP
    return (angle(qp) - angle(qm)) / (2 * STEP)


def _derive(sk: Skeleton, frame, dof: str) -> dict | None:
    """The measure for one limb DoF: {'plus', 'minus', 'measure', 'value'}; None outside the limbs."""
    joint, kind = joint_of(dof)
    s = dof[0] if dof[:1] in "RL" else ""
    L = {k: f"{s}{b}" for k, b in LANDMARKS.items()}
    if s == "" or any(b not in sk.kin.index for b in L.values()):
        return None
    w = sk.axes[sk.names.index(dof)]
    side = 1.0 if (sk.centre(L["hip" if joint in ("Hip", "Knee", "Ankle") else "shoulder"]) - frame["midline"]) \
        @ frame["right"] > 0 else -1.0
    out_dir = side * frame["right"]

    key = (joint, kind)
    if key in (("Hip", "flexion"), ("Shoulder", "flexion")):
        v = float(w @ frame["right"])
        return _named(v, "flexion", "extension", "axis . right (+: the bone swings cranially)")
    if key == ("Knee", "flexion"):
        v = _angle_rate(sk, L["hip"], L["knee"], L["ankle"], dof)
        return _named(-v, "flexion", "extension", "-d(angle hip-knee-ankle)/dq")
    if key == ("Elbow", "flexion"):
        v = _angle_rate(sk, L["shoulder"], L["elbow"], L["wrist"], dof)
        return _named(-v, "flexion", "extension", "-d(angle shoulder-elbow-wrist)/dq")
    if key == ("Ankle", "flexion"):
        v = _angle_rate(sk, L["knee"], L["ankle"], L["toe"], dof)
        return _named(-v, "dorsiflexion", "plantarflexion", "-d(angle knee-ankle-toe)/dq")
    if key in (("Hip", "adduction"), ("Shoulder", "adduction")):
        proximal, distal = (L["hip"], L["knee"]) if joint == "Hip" else (L["shoulder"], L["elbow"])
        return _named(_swing(sk, proximal, distal, dof) @ out_dir, "abduction", "adduction",
                      f"d({'knee' if joint == 'Hip' else 'elbow'} centre)/dq . lateral / lever")
    if key == ("Ankle", "adduction"):
        return _named(_swing(sk, L["ankle"], L["toe"], dof) @ out_dir, "abduction", "adduction",
                      "d(toe)/dq . lateral / lever")
    forearm = _unit(sk.centre(L["wrist"]) - sk.centre(L["elbow"]))
    if key in (("Wrist", "adduction"), ("Wrist", "flexion")):
        radial = _radial(sk, L, forearm)
        r = _swing(sk, L["wrist"], L["fingertip"], dof)
        if kind == "adduction":
            return _named(float(r @ radial), "abduction", "adduction",
                          "d(fingertip)/dq . radial / lever (+: radial deviation)")
        palmar = side * np.cross(radial, forearm)
        return _named(float(r @ palmar), "flexion", "extension", "d(fingertip)/dq . palmar / lever")
    if key == ("Elbow", "supination"):
        return _named(side * float(w @ forearm), "supination", "pronation", "side * axis . (elbow -> wrist)")
    if key in (("Hip", "rotation"), ("Shoulder", "rotation")):
        a, b = (L["hip"], L["knee"]) if joint == "Hip" else (L["shoulder"], L["elbow"])
        f = _unit(sk.centre(b) - sk.centre(a))
        return _named(-side * float(w @ f), "internal rotation", "external rotation",
                      "-side * axis . (proximal -> distal joint centre)")
    if key == ("Ankle", "inversion"):
        f = _unit(sk.centre(L["toe"]) - sk.centre(L["ankle"]))
        return _named(side * float(w @ f), "inversion", "eversion", "side * axis . (ankle -> toe)")
    return None


def _swing(sk, proximal: str, distal: str, dof: str) -> np.ndarray:
    """Velocity of the distal landmark per unit dq divided by its distance from the proximal one: a
    rotation about an axis normal to the bone gives a unit vector, one about the bone's own axis ~0."""
    return sk.rate(distal, dof) / np.linalg.norm(sk.centre(distal) - sk.centre(proximal))


def _radial(sk, L, forearm):
    """Unit vector from the ulna's distal quarter to the radius's, normal to the forearm's axis."""
    ends = []
    for bone in ("Radius", "Ulna"):
        v = sk.vertices(f"{L['wrist'][0]}{bone}")
        t = v @ forearm
        ends.append(v[t >= t.max() - 0.25 * (t.max() - t.min())].mean(axis=0))
    d = ends[0] - ends[1]
    return _unit(d - forearm * (d @ forearm))


def _named(value: float, plus: str, minus: str, measure: str) -> dict:
    if abs(value) < MIN_MARGIN:
        return {"plus": None, "minus": None, "measure": measure, "value": value}
    return {"plus": plus if value > 0 else minus, "minus": minus if value > 0 else plus,
            "measure": measure, "value": value}


def derive(model: Model, q: np.ndarray | None = None) -> dict[str, dict]:
    """DoF -> {'plus', 'minus' (function names with the joint, e.g. 'hip flexion'), 'derived',
    'measure', 'value'} for every DoF, measured at pose q (default the rest pose)."""
    if q is None:
        q = model.pose_vector(model.poses.get("rest", {}))
    sk = Skeleton(model, q)
    frame = body_frame(sk)
    out = {}
    for dof in sk.names:
        joint, kind = joint_of(dof)
        got = _derive(sk, frame, dof)
        if got is None:
            plus, minus = (kind, OPPOSITE[kind]) if kind in OPPOSITE and kind != "rotation" else (f"{kind} +", f"{kind} -")
            out[dof] = {"plus": f"{joint.lower()} {plus}", "minus": f"{joint.lower()} {minus}", "derived": False,
                        "measure": "from the DoF's name (not a limb joint)", "value": None}
            continue
        if got["plus"] is None:  # the DoF hardly moves the way its name says: say so, do not guess
            twins = [o for o in sk.names if o != dof and o.split("_")[0] == dof.split("_")[0]
                     and abs(float(sk.axes[sk.names.index(o)] @ sk.axes[sk.names.index(dof)])) > 0.999]
            out[dof] = {"plus": f"{joint.lower()} {kind} +", "minus": f"{joint.lower()} {kind} -", "derived": False,
                        "measure": got["measure"], "value": round(float(got["value"]), 6),
                        "note": f"|{got['measure']}| = {abs(got['value']):.3f} < {MIN_MARGIN}: the DoF barely moves "
                                f"as a {kind}" + (f"; its axis is collinear with {', '.join(twins)}" if twins else "")}
            continue
        out[dof] = {"plus": f"{joint.lower()} {got['plus']}", "minus": f"{joint.lower()} {got['minus']}",
                    "derived": True, "measure": got["measure"], "value": round(float(got["value"]), 6)}
    return out


CONVENTION = (
    "Direction labels are measured on the skeleton at the rest pose, not read from DoF names: "
    "hip/shoulder flexion swings the bone cranially (shoulder: human convention, flexion = protraction); "
    "knee/elbow flexion closes the angle between the long bones; ankle dorsiflexion closes the "
    "knee-ankle-toe angle; wrist flexion moves the fingertips palmar (palm normal from the radius and "
    "ulna); abduction moves the distal joint (wrist: the fingertips towards the radius) away from the "
    "sagittal plane; supination turns the radius about the elbow-wrist axis so the palm turns up; internal "
    "rotation turns the bone's front medially; inversion turns the sole medially.")
