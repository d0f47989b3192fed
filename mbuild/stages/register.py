"""Register stage (paper §II-C2a): a least-squares affine transform per bone (by default restricted
to the bones' anatomical frames: a rotation and a scale per axis), Charles et al.'s bone
onto this model's, from corresponding landmarks that are derived by code, the same way on both
bones; then every path point of the Charles muscles is carried onto this model's bones.

Landmarks come from each bone's points and its joint centres, in an anatomical frame
(e1 = proximal -> distal joint centre, e2 = the model's lateral direction made orthogonal to e1,
e3 = e1 x e2): extremes of the bone within slabs along e1 (condyles, malleoli, trochanter, ...),
a sphere fit to the femoral head, and the joint centres. A landmark set that does not span 3-D
is refused. The fit may then be refined by ICP on the bone surfaces (the pelvis: the right
hemipelvis, see surface.py) and warped onto this model's surface by a thin-plate spline. The report
gives, after each step, the RMS landmark residual and the distance from the registered Charles
points to this model's bone surface."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import yaml
from scipy.spatial import cKDTree

from mbuild.core.errors import MbuildError
from mbuild.core.kinematics import frame_in as _in_frame
from mbuild.core.kinematics import zero_pose_frames as _zero_pose_frames
from mbuild.core.model import Model
from mbuild.inputs.recipe import LANDMARKS
from mbuild.inputs.sources import Manifest
from mbuild.stages import surface
from mbuild.stages.surface import Surface



def sphere_fit(P: np.ndarray) -> tuple[np.ndarray, float]:
    """Least-squares sphere through points: |p|^2 = 2 c.p + (r^2 - |c|^2)."""
    A = np.c_[2 * P, np.ones(len(P))]
    b = (P * P).sum(1)
    sol, *_ = np.linalg.lstsq(A, b, rcond=None)
    c = sol[:3]
    return c, float(np.sqrt(sol[3] + c @ c))


def frame(proximal: np.ndarray, distal: np.ndarray, lateral: np.ndarray) -> np.ndarray:
    e1 = distal - proximal
    e1 = e1 / np.linalg.norm(e1)
    e2 = lateral - (lateral @ e1) * e1
    e2 = e2 / np.linalg.norm(e2)
    return np.array([e1, e2, np.cross(e1, e2)])


def _pick(P, u, mask, key, sign):
    idx = np.flatnonzero(mask)
    if len(idx) == 0:
        raise MbuildError("no bone points in the region of a landmark", key=key)
    return P[idx[np.argmax(sign * u[idx])]]


def landmarks(procedure: str, P: np.ndarray, proximal: np.ndarray, distal: np.ndarray,
              lateral: np.ndarray, cranial: np.ndarray) -> dict[str, np.ndarray]:
    """Named landmarks of one bone (points P, joint centres, directions, all in the bone's frame)."""
    if procedure == "pelvis":
        E = frame(proximal, proximal + cranial, lateral)
        u = (P - proximal) @ E.T
        # extremes taken within the cranial (ilium) and caudal (ischium) parts: over the whole bone
        # the dorsal- and lateral-most points fall on different anatomy in the two pelves
        cranial_part = u[:, 0] > 0.5 * u[:, 0].max()
        caudal_part = u[:, 0] < 0.5 * u[:, 0].min()
        ventral = u[:, 2] > np.median(u[:, 2])
        out = {"acetabulum_centre": proximal,
               "cranial_tip_of_ilium": P[np.argmax(u[:, 0])],
               "caudal_tip_of_ischium": P[np.argmin(u[:, 0])],
               "ventral_most": P[np.argmax(u[:, 2])],
               "pubic_symphysis": _pick(P, -u[:, 1], ventral & (u[:, 0] < 0), "pubic_symphysis", +1),
               "iliac_wing_lateral": _pick(P, u[:, 1], cranial_part, "iliac_wing_lateral", +1),
               "iliac_crest_dorsal": _pick(P, u[:, 2], cranial_part, "iliac_crest_dorsal", -1),
               "ischium_dorsal": _pick(P, u[:, 2], caudal_part, "ischium_dorsal", -1)}
        return out
    E = frame(proximal, distal, lateral)
    u = (P - proximal) @ E.T
    L = float(np.linalg.norm(distal - proximal))
    s = u[:, 0] / L
    if procedure == "long_bone_femur":
        head_region = (s < 0.12) & (u[:, 1] < np.median(u[s < 0.12, 1]))
        centre, _ = sphere_fit(P[head_region])
        return {"femoral_head_centre": centre,
                "knee_joint_centre": distal,
                "greater_trochanter": _pick(P, -s, u[:, 1] > 0, "greater_trochanter", +1),
                "lateral_condyle": _pick(P, u[:, 1], s > 0.85, "lateral_condyle", +1),
                "medial_condyle": _pick(P, u[:, 1], s > 0.85, "medial_condyle", -1),
                "distal_end": P[np.argmax(s)],
                "anterior_midshaft": _pick(P, u[:, 2], (s > 0.4) & (s < 0.6), "anterior_midshaft", -1),
                "posterior_midshaft": _pick(P, u[:, 2], (s > 0.4) & (s < 0.6), "posterior_midshaft", +1)}
    if procedure == "long_bone_tibia":
        return {"knee_joint_centre": proximal,
                "ankle_joint_centre": distal,
                "lateral_plateau": _pick(P, u[:, 1], s < 0.1, "lateral_plateau", +1),
                "medial_plateau": _pick(P, u[:, 1], s < 0.1, "medial_plateau", -1),
                "tibial_tuberosity": _pick(P, u[:, 2], s < 0.3, "tibial_tuberosity", -1),
                "lateral_malleolus": _pick(P, u[:, 1], s > 0.9, "lateral_malleolus", +1),
                "medial_malleolus": _pick(P, u[:, 1], s > 0.9, "medial_malleolus", -1),
                "proximal_end": P[np.argmin(s)]}
    if procedure == "foot":
        return {"ankle_joint_centre": proximal,
                "mtp_joint_centre": distal,
                "heel": P[np.argmin(s)],
                "lateral_metatarsal_head": _pick(P, u[:, 1], s > 0.8, "lateral_metatarsal_head", +1),
                "medial_metatarsal_head": _pick(P, u[:, 1], s > 0.8, "medial_metatarsal_head", -1),
                "dorsal_midfoot": _pick(P, u[:, 2], (s > 0.3) & (s < 0.7), "dorsal_midfoot", -1),
                "plantar_midfoot": _pick(P, u[:, 2], (s > 0.3) & (s < 0.7), "plantar_midfoot", +1)}
    raise MbuildError(f"unknown landmark procedure {procedure!r}", file=LANDMARKS, key="procedure")


def _affine_lstsq(src, dst, w):
    sw = np.sqrt(w)[:, None]
    B, *_ = np.linalg.lstsq(np.c_[src, np.ones(len(src))] * sw, dst * sw, rcond=None)
    return B[:3].T, B[3]


# Joint centres are what moment arms are measured about: the fit holds them ten times as hard
JOINT_CENTRE_WEIGHT = 3.0


def landmark_weights(names: list[str]) -> np.ndarray:
    return np.array([JOINT_CENTRE_WEIGHT if n.endswith("joint_centre") or n in ("acetabulum_centre",
                     "femoral_head_centre") else 1.0 for n in names])


def fit_affine(src: np.ndarray, dst: np.ndarray, key: str, w: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """A, t minimising sum w_i |A src_i + t - dst_i|^2; refuses sets that do not span 3-D."""
    if len(src) < 6:
        raise MbuildError(f"{len(src)} landmarks: at least six are needed", file=LANDMARKS, key=key)
    for name, X in (("Charles", src), ("this model's", dst)):
        sv = np.linalg.svd(X - X.mean(0), compute_uv=False)
        if sv[2] < 0.05 * sv[0]:
            raise MbuildError(f"{name} landmarks are (nearly) coplanar or collinear: singular values "
                              f"{sv[0]:.2e} {sv[1]:.2e} {sv[2]:.2e}", file=LANDMARKS, key=key)
    return _affine_lstsq(src, dst, np.ones(len(src)) if w is None else w)


def fit_anatomical(src: np.ndarray, dst: np.ndarray, E_src: np.ndarray, E_dst: np.ndarray, key: str,
                   w: np.ndarray | None = None):
    """Affine restricted to the bones' anatomical frames: rotate the Charles frame onto this model's
    and scale each anatomical axis on its own, u_dst,k = s_k u_src,k + c_k, fitted by least squares
    per axis. Nine parameters instead of twelve, none of them able to shear or flatten the bone."""
    fit_affine(src, dst, key)  # the same refusal of degenerate sets
    return _anatomical_lstsq(src, dst, np.ones(len(src)) if w is None else w, E_src, E_dst, key)


def _anatomical_lstsq(src, dst, w, E_src, E_dst, key):
    us, ud = src @ E_src.T, dst @ E_dst.T
    sw = np.sqrt(w)
    s, c = np.empty(3), np.empty(3)
    for k in range(3):
        (s[k], c[k]), *_ = np.linalg.lstsq(np.c_[us[:, k], np.ones(len(us))] * sw[:, None], ud[:, k] * sw, rcond=None)
    if np.any(s <= 0):
        raise MbuildError(f"landmarks reverse an anatomical axis (scales {s.round(3)})", file=LANDMARKS, key=key)
    return E_dst.T @ np.diag(s) @ E_src, E_dst.T @ c


@dataclass
class Registration:
    bone: str
    charles_body: str
    frame_body: str  # the mouse body whose frame the transform maps into
    A: np.ndarray
    t: np.ndarray
    landmarks: dict[str, tuple[np.ndarray, np.ndarray]]  # name -> (charles, mouse)
    rms_residual: float = 0.0
    surface_distance: dict = field(default_factory=dict)
    method: str = "anatomical"
    warp: object = None  # displacement field after the affine map (mm -> mm), or None
    stages: list = field(default_factory=list)  # residuals after each step of the fit
    surface: object = None  # the target region (surface.Surface), not reported

    def affine(self, P: np.ndarray) -> np.ndarray:
        return P @ self.A.T + self.t

    def apply(self, P: np.ndarray) -> np.ndarray:
        X = self.affine(np.atleast_2d(P))
        if self.warp is not None:
            X = X + 1e-3 * self.warp(1e3 * X)
        return X.reshape(np.shape(P))


def icp(P: np.ndarray, surface: Surface, A: np.ndarray, t: np.ndarray,
        lm_src: np.ndarray, lm_dst: np.ndarray, solve, iterations: int = 30, trim: float = 90.0,
        anchor: float = 1.0, weights: np.ndarray | None = None):
    """Refine a map of points P onto a surface: symmetric closest-point pairs (P to the surface, and
    the surface's vertices to the mapped P), the worst (100 - trim) % of each dropped, with the
    landmark pairs kept in as anchors weighted like all the surface pairs together. `solve(src, dst,
    w)` is the registration's own weighted least squares, so the refinement stays in its family."""
    V = _subsample(surface.mesh.vertices, 4000)
    lw = np.ones(len(lm_src)) if weights is None else weights / weights.mean()
    for _ in range(iterations):
        X = P @ A.T + t
        Y, d = surface.nearest(X)
        keep = d <= np.percentile(d, trim)
        dv, iv = cKDTree(X).query(V)
        keep_v = dv <= np.percentile(dv, trim)
        src = np.concatenate([P[keep], P[iv[keep_v]]])
        dst = np.concatenate([Y[keep], V[keep_v]])
        w = np.concatenate([np.ones(len(src)), anchor * len(src) / len(lm_src) * lw])
        A_new, t_new = solve(np.concatenate([src, lm_src]), np.concatenate([dst, lm_dst]), w)
        done = np.abs(A_new - A).max() < 1e-6 and np.abs(t_new - t).max() < 1e-9
        A, t = A_new, t_new
        if done:
            break
    return A, t


def _subsample(X: np.ndarray, n: int) -> np.ndarray:
    """At most n of the rows, evenly strided (deterministic)."""
    return X if len(X) <= n else X[np.linspace(0, len(X) - 1, n).astype(int)]


# Thin-plate-spline warp after the affine fit (as OpenSim Creator's mesh warper, but fed by surface
# correspondences as well as the landmarks). Coordinates in mm. The smoothing trades the fit to the
# closest-point pairs (noisy: a closest point is not the anatomical match) against bending.
TPS_SMOOTHING = 1.0
TPS_ITERATIONS = 5
TPS_POINTS = 500


def tps_warp(P: np.ndarray, reg: Registration, lm_src: np.ndarray, lm_dst: np.ndarray, surface: Surface,
             trim: float = 90.0):
    """A displacement field (mm) on the affinely mapped Charles bone that carries its points onto
    this model's surface: iterated symmetric closest-point pairs, with the joint centres (lm_src ->
    lm_dst, and any other landmark the bone holds) held exactly, as moment arms are taken about them. The other landmarks are left out: an
    extreme point in a slab is not always the same anatomy on both bones (the tibial tuberosity's
    pair is 5 mm apart after the fit), and the surface pairs place the bone without them."""
    from scipy.interpolate import RBFInterpolator

    X0 = 1e3 * reg.affine(_subsample(P, TPS_POINTS))
    L0, Ld = 1e3 * reg.affine(lm_src), 1e3 * lm_dst
    V = 1e3 * _subsample(surface.mesh.vertices, TPS_POINTS)
    warp = None
    for _ in range(TPS_ITERATIONS):
        X = X0 if warp is None else X0 + warp(X0)
        Y, d = surface.nearest(1e-3 * X)
        Y, d = 1e3 * Y, 1e3 * d
        keep = d <= np.percentile(d, trim)
        dv, iv = cKDTree(X).query(V)
        keep_v = dv <= np.percentile(dv, trim)
        # a target vertex pulls the Charles point nearest to it; several pulls on one point average
        pull = np.zeros_like(X0)
        count = np.zeros(len(X0))
        np.add.at(pull, iv[keep_v], V[keep_v] - X0[iv[keep_v]])
        np.add.at(count, iv[keep_v], 1)
        fwd = np.flatnonzero(keep)
        np.add.at(pull, fwd, Y[fwd] - X0[fwd])
        np.add.at(count, fwd, 1)
        used = count > 0
        src = np.concatenate([X0[used], L0])
        disp = np.concatenate([pull[used] / count[used][:, None], Ld - L0])
        smoothing = np.r_[np.full(used.sum(), TPS_SMOOTHING), np.zeros(len(L0))]
        warp = RBFInterpolator(src, disp, kernel="thin_plate_spline", smoothing=smoothing)
    return warp


def register(mouse: Model, charles: Model, manifest: Manifest, config: dict | None = None,
             refine: bool = False, warp: bool = False) -> dict[str, Registration]:
    """Per bone: landmarks -> anatomical (or affine) fit -> ICP (`refine`) -> thin-plate-spline
    warp (`warp`); the residuals after each step are in `Registration.stages`."""
    from concurrent.futures import ThreadPoolExecutor

    cfg = config or yaml.safe_load(LANDMARKS.read_text())
    mf, cf = _zero_pose_frames(mouse), _zero_pose_frames(charles)
    out = {}
    # the residuals only report (no step uses them), and their exact closest points take as long as
    # the fit: one thread works them out while the fit goes on
    with ThreadPoolExecutor(1) as pool:
        for bone, spec in cfg["bones"].items():
            out[bone] = _register_bone(mouse, charles, manifest, cfg, bone, spec, mf, cf, refine, warp, pool)
        for reg in out.values():
            reg.stages = [s.result() for s in reg.stages]
            last = reg.stages[-1]
            reg.rms_residual = last["rms_landmark_residual_m"]
            reg.surface_distance = last["surface_distance"]
    return out


def _register_bone(mouse: Model, charles: Model, manifest: Manifest, cfg: dict, bone: str, spec: dict, mf, cf,
                   refine: bool, warp: bool, pool) -> Registration:
    c, m = spec["charles"], spec["mouse"]
    key = f"bones.{bone}"
    # Charles side
    P = np.loadtxt(manifest.resolve(c["points"])) * manifest.get(c["points"]).scale
    cb = c["body"]
    Rc0 = cf[cb][0]
    c_lat, c_cran = Rc0.T @ np.array(cfg["charles"]["lateral"], float), Rc0.T @ np.array(cfg["charles"]["cranial"], float)
    if spec["procedure"] == "pelvis":
        c_prox, c_dist = charles.joints[c["hip"]].position, None
    else:
        c_prox = charles.joints[cb].child_position
        c_dist = charles.joints[c["distal"]].position
    # mouse side, in the first body's frame: the region of the bone that Charles's corresponds to
    ref = m["bodies"][0]
    mesh = surface.union(mouse, m["bodies"], mf, ref)
    Rm0 = mf[ref][0]
    m_lat, m_cran = Rm0.T @ np.array(cfg["mouse"]["lateral"], float), Rm0.T @ np.array(cfg["mouse"]["cranial"], float)
    if spec["procedure"] == "pelvis":
        m_prox, m_dist = mouse.joints[m["hip"]].position, None
        if m.get("half") == "right":
            other = mouse.joints[m["other_hip"]].position
            mesh = surface.half(surface.main_pieces(mesh), (m_prox + other) / 2, (m_prox - other) / np.linalg.norm(m_prox - other))
    else:
        m_prox = np.zeros(3)
        distal = m["distal"] if isinstance(m["distal"], list) else [m["distal"]]
        m_dist = np.mean([_in_frame(mf, d, ref)[1] for d in distal], axis=0)
    target = Surface(mesh, SAMPLE_SPACING)
    V = mesh.vertices
    lc = landmarks(spec["procedure"], P, c_prox, c_dist, c_lat, c_cran)
    lm = landmarks(spec["procedure"], V, m_prox, m_dist, m_lat, m_cran)
    names = list(lc)
    method = spec.get("method", cfg.get("method", "anatomical"))
    src_l, dst_l = np.array([lc[n] for n in names]), np.array([lm[n] for n in names])
    w_l = landmark_weights(names)
    if method == "affine":
        A, t = fit_affine(src_l, dst_l, key, w_l)
        solve = _affine_lstsq
    elif method == "anatomical":
        def E(prox, dist, lat, cran):
            return frame(prox, prox + cran, lat) if dist is None else frame(prox, dist, lat)
        Es, Ed = E(c_prox, c_dist, c_lat, c_cran), E(m_prox, m_dist, m_lat, m_cran)
        A, t = fit_anatomical(src_l, dst_l, Es, Ed, key, w_l)

        def solve(src, dst, w, Es=Es, Ed=Ed, key=key):
            return _anatomical_lstsq(src, dst, w, Es, Ed, key)
    else:
        raise MbuildError(f"unknown registration method {method!r}: expected anatomical or affine",
                          file=LANDMARKS, key=f"{key}.method")
    reg = Registration(bone, cb, ref, A, t, {n: (lc[n], lm[n]) for n in names}, method=method, surface=target)
    reg.stages.append(_residuals("landmarks", reg, P, src_l, dst_l, target, pool))
    if refine:
        reg.A, reg.t = icp(P, target, A, t, src_l, dst_l, solve, weights=w_l)
        reg.stages.append(_residuals("icp", reg, P, src_l, dst_l, target, pool))
    if warp:
        # the joint centres, and the landmarks the bone's `warp_holds` names (anatomy the
        # surface pairs alone misplace)
        unknown = sorted(set(spec.get("warp_holds", [])) - set(names))
        if unknown:
            raise MbuildError(f"warp_holds names {', '.join(unknown)}, not a landmark of this bone "
                              f"(its landmarks: {', '.join(names)})", file=LANDMARKS, key=f"{key}.warp_holds")
        joints = (w_l == JOINT_CENTRE_WEIGHT) | np.isin(names, spec.get("warp_holds", []))
        reg.warp = tps_warp(P, reg, src_l[joints], dst_l[joints], target)
        reg.stages.append(_residuals("tps", reg, P, src_l, dst_l, target, pool))
    return reg


# spacing of the surface sample that the iterations' closest points come from (m)
SAMPLE_SPACING = 5e-5


def _residuals(step: str, reg: Registration, P, src_l, dst_l, target: Surface, pool):
    """The step's residuals, as a future: the points are mapped now (the next step changes `reg`),
    their closest points on the surface found by `pool`."""
    res, X = reg.apply(src_l) - dst_l, reg.apply(P)
    return pool.submit(_residual_report, step, res, X, len(P), target)


def _residual_report(step: str, res: np.ndarray, X: np.ndarray, n: int, target: Surface) -> dict:
    _, d = target.closest(X)
    return {"step": step, "rms_landmark_residual_m": float(np.sqrt((res ** 2).sum(1).mean())),
            "surface_distance": {"median_m": float(np.median(d)), "p95_m": float(np.percentile(d, 95)),
                                 "max_m": float(d.max()), "points": int(n)}}
