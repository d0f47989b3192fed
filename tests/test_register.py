"""Registration and scaling: exact recoveries on synthetic data, refusal of degenerate landmark
sets, and a self-consistency check of the Modenese scaling on the Charles model itself."""

from __future__ import annotations

import numpy as np
import pytest

from mbuild.core.errors import MbuildError
from mbuild.stages import register


def test_sphere_fit_recovers_a_sphere():
    rng = np.random.default_rng(0)
    d = rng.normal(size=(200, 3))
    P = np.array([1e-3, -2e-3, 5e-4]) + 7e-4 * d / np.linalg.norm(d, axis=1)[:, None]
    c, r = register.sphere_fit(P)
    assert np.allclose(c, [1e-3, -2e-3, 5e-4], atol=1e-15) and r == pytest.approx(7e-4, rel=1e-12)


def test_affine_fit_is_exact_on_exact_data():
    rng = np.random.default_rng(1)
    A = np.eye(3) + 0.3 * rng.normal(size=(3, 3))
    t = rng.normal(size=3) * 1e-3
    X = rng.normal(size=(8, 3)) * 1e-2
    A2, t2 = register.fit_affine(X, X @ A.T + t, "test")
    assert np.allclose(A2, A, atol=1e-12) and np.allclose(t2, t, atol=1e-14)


def test_anatomical_fit_recovers_axis_scales():
    rng = np.random.default_rng(2)
    Es = register.frame(np.zeros(3), np.array([0.0, -1.0, 0.0]), np.array([0.0, 0.0, 1.0]))
    Ed = register.frame(np.zeros(3), np.array([0.0, 0.0, -1.0]), np.array([1.0, 0.0, 0.0]))
    S = np.diag([1.5, 1.2, 0.9])
    X = rng.normal(size=(9, 3)) * 1e-2
    Y = (X @ Es.T) @ S @ Ed + np.array([1e-3, 0, 2e-3])
    A, t = register.fit_anatomical(X, Y, Es, Ed, "test")
    assert np.allclose(X @ A.T + t, Y, atol=1e-15)
    assert np.allclose(np.sort(np.linalg.svd(A, compute_uv=False)), [0.9, 1.2, 1.5])


@pytest.mark.parametrize("case", ["coplanar", "too few"])
def test_degenerate_landmarks_are_refused(case):
    rng = np.random.default_rng(3)
    X = rng.normal(size=(8, 3))
    if case == "coplanar":
        X[:, 2] = 0.3 * X[:, 0] - 0.1 * X[:, 1]
        with pytest.raises(MbuildError, match="coplanar"):
            register.fit_affine(X, X, "bones.femur")
    else:
        with pytest.raises(MbuildError, match="at least six"):
            register.fit_affine(X[:5], X[:5], "bones.femur")


@pytest.mark.slow
def test_registration_of_the_real_bones(data_root):
    from mbuild.inputs import recipe
    from mbuild.stages import pipeline
    from mbuild.inputs import osim_read

    model, _, manifest = pipeline.load(__import__("conftest").REPO / "recipes" / "mouse.yaml", str(data_root))
    charles = osim_read.read(data_root / "charles-hindlimb" / "charles_hindlimb.osim", warn=lambda s: None)
    regs = register.register(model, charles, manifest)
    assert set(regs) == {"pelvis", "femur", "tibia", "pedal"}
    for bone, r in regs.items():
        assert len(r.landmarks) >= 6
        sv = np.linalg.svd(r.A, compute_uv=False)
        assert np.linalg.det(r.A) > 0 and sv.min() > 0.5 and sv.max() < 2.5, (bone, sv)
        # registered Charles bone points lie near this model's bone surface
        assert r.surface_distance["median_m"] < 1e-3, bone
    # the femur scales by about the thigh-length ratio along its axis (24.5 / 16.25 = 1.51)
    assert regs["femur"].surface_distance["median_m"] < 4e-4
    assert 1.3 < np.linalg.svd(regs["femur"].A, compute_uv=False).max() < 1.7


@pytest.mark.slow
def test_modenese_scaling_recovers_the_reference_on_itself(data_root):
    """Scaling the Charles model onto itself must return Charles's own l_opt and l_slack."""
    from mbuild.inputs import osim_read
    from mbuild.core.model import Muscle
    from mbuild.stages import scale, viapoints

    path = data_root / "charles-hindlimb" / "charles_hindlimb.osim"
    charles = osim_read.read(path, warn=lambda s: None)
    ref = viapoints.OpenSimReference(path)
    for name in ("TA", "EDL", "PT", "VI"):
        cm = charles.muscles[name]
        if cm.wraps:
            continue
        m = Muscle(**{**cm.__dict__, "name": f"R_{name}"})
        dofs = [d for d in charles.spanned_dofs([w.body for w in cm.waypoints]) if d != "zR_TorsoToPelvis"]
        r = scale.modenese(charles, charles, m, ref, lambda Q: Q, dofs, n=5)
        assert r["l_opt_m"] == pytest.approx(cm.l_opt, rel=1e-9), name
        assert r["l_slack_m"] == pytest.approx(cm.l_slack, rel=1e-9), name
        assert r["rms_residual_m"] < 1e-12


def test_pose_map_angles_recover_a_composed_rotation():
    """The batched Gauss-Newton of the pose map finds the angles that composed a rotation."""
    from mbuild.core.kinematics import axis_angle_matrices
    from mbuild.stages.transfer import solve_angles

    rng = np.random.default_rng(4)
    axes = [np.array([0.0, 0, 1]), np.array([1.0, 0, 0]), np.array([0.0, 1, 0])]
    th = rng.uniform(-1.2, 1.2, size=(20, 3))
    R = np.broadcast_to(np.eye(3), (20, 3, 3))
    for i, a in enumerate(axes):
        R = R @ axis_angle_matrices(a, th[:, i])
    got = solve_angles(axes, R)
    # the tiny pull towards zero moves the optimum by ~1e-8 rad
    assert np.abs(got - th).max() < 1e-6


def test_right_hemipelvis_region_drops_the_other_half_and_loose_pieces():
    import trimesh

    from mbuild.stages import surface

    # one shell across the midline (both hemipelves joined at the symphysis), finely meshed, and a
    # separate coarse shell (a sacral vertebra)
    pelves = trimesh.creation.box((5.0, 1.0, 1.0)).subdivide().subdivide().subdivide()
    loose = trimesh.creation.box((0.2, 0.2, 0.2))
    loose.apply_translation([0.3, 2.0, 0])
    whole = trimesh.util.concatenate([pelves, loose])
    kept = surface.half(surface.main_pieces(whole), np.zeros(3), np.array([1.0, 0, 0]))
    assert (kept.triangles_center[:, 0] > 0).all()
    assert kept.vertices[:, 1].max() < 1.0  # the loose piece is gone
    assert kept.vertices[:, 0].max() == pytest.approx(2.5)


@pytest.mark.slow
def test_registration_steps_bring_the_charles_bones_onto_the_surface(data_root):
    """ICP then the thin-plate-spline warp: each bone's registered points end nearer this model's
    surface than the landmark fit put them, the joint centres stay where they were matched, and the
    pelvis is registered within the right hemipelvis."""
    import yaml

    from mbuild.inputs import recipe

    from mbuild.stages import pipeline
    from mbuild.inputs import osim_read

    model, _, manifest, _ = recipe.prepare(__import__("conftest").REPO / "recipes" / "mouse.yaml", str(data_root))
    charles = osim_read.read(data_root / "charles-hindlimb" / "charles_hindlimb.osim", warn=lambda s: None)
    cfg = yaml.safe_load(register.LANDMARKS.read_text())
    regs = register.register(model, charles, manifest, cfg, refine=True, warp=True)
    for bone, r in regs.items():
        first, last = r.stages[0], r.stages[-1]
        assert [s["step"] for s in r.stages] == ["landmarks", "icp", "tps"]
        assert last["surface_distance"]["median_m"] < 0.5 * first["surface_distance"]["median_m"], bone
        assert last["surface_distance"]["p95_m"] < 1e-3, bone
        for name, (c, m) in r.landmarks.items():
            if register.landmark_weights([name])[0] == register.JOINT_CENTRE_WEIGHT:
                assert np.linalg.norm(r.apply(c) - m) < 1e-6, (bone, name)
    pelvis = regs["pelvis"].surface.mesh
    hips = model.joints["RFemur"].position, model.joints["LFemur"].position
    lateral = (hips[0] - hips[1]) / np.linalg.norm(hips[0] - hips[1])
    assert ((pelvis.triangles_center - (hips[0] + hips[1]) / 2) @ lateral > 0).all()
    from mbuild.stages import surface

    assert len(np.unique(surface.pieces(pelvis))) == 1  # no sacral vertebra left


def test_wrap_objects_carried_by_a_known_map(data_root):
    """Charles's wrap objects carried onto Charles himself: by the identity they are unchanged; by a
    uniform scale about each bone's origin, their centres and sizes scale and their frames do not turn."""
    from mbuild.inputs import osim_read
    from mbuild.stages import wraps

    charles = osim_read.read(data_root / "charles-hindlimb" / "charles_hindlimb.osim", warn=lambda s: None)
    names = sorted({w for m in charles.muscles.values() for w in m.wraps})
    bodies = sorted({charles.wrap_objects[n].body for n in names})
    cfg = {"carried_by": {b: b for b in bodies}, "targets": {b: [b] for b in bodies}}
    for k in (1.0, 1.7):
        regs = {b: register.Registration(b, b, b, k * np.eye(3), np.zeros(3), {}) for b in bodies}
        out = wraps.carry(charles, charles, regs, cfg, names)
        assert set(out) == {f"R_{n}" for n in names}
        for n in names:
            w, c = charles.wrap_objects[n], out[f"R_{n}"]
            assert c.body == w.body and c.kind == w.kind and c.quadrant == w.quadrant
            assert np.allclose(c.position, k * np.asarray(w.position), atol=1e-12)
            assert np.allclose(c.rotation, w.rotation, atol=1e-9)
            assert np.allclose(c.dimensions, k * np.asarray(w.dimensions), rtol=1e-9)


def test_transferred_points_stay_on_one_chain_of_the_skeleton():
    """Two rays of a foot (tarsus -> metatarsal -> phalanx, twice): the nearest bone of each point
    alone zigzags between the toes; the chosen bones are the cheapest assignment (brute force over
    every assignment) among those whose consecutive bones are equal or ancestor and descendant."""
    import itertools
    from types import SimpleNamespace

    from conftest import on_one_line
    from mbuild.stages.transfer import on_one_chain

    parent = {"Meta1": "Tarsus", "Meta2": "Tarsus", "Phal1": "Meta1", "Phal2": "Meta2", "Tarsus": "Tibia"}
    mouse = SimpleNamespace(joints={c: SimpleNamespace(parent=p) for c, p in parent.items()})
    rng = np.random.default_rng(3)
    bones = ["Tarsus", "Meta1", "Meta2", "Phal1", "Phal2"]

    for _ in range(50):
        d = [{b: float(rng.uniform(0, 1)) for b in rng.choice(bones, size=3, replace=False)} for _ in range(5)]
        d[2], d[3], d[4] = {"Phal1": 0.1, "Phal2": 0.2}, {"Phal1": 0.3, "Phal2": 0.05}, {"Phal1": 0.1, "Phal2": 0.2}
        ok = [a for a in itertools.product(*d)
              if all(on_one_line(parent, x, y) for x, y in zip(a, a[1:]))]
        if not ok:
            continue
        best = min(ok, key=lambda a: (sum(d[k][b] for k, b in enumerate(a)), a))
        got = on_one_chain(mouse, d)
        assert sum(d[k][b] for k, b in enumerate(got)) == pytest.approx(sum(d[k][b] for k, b in enumerate(best)))
        assert all(on_one_line(parent, x, y) for x, y in zip(got, got[1:]))
        assert got[2] == got[3] == got[4]  # nearest alone: Phal1 -> Phal2 -> Phal1


def test_extra_via_points_name_a_muscle_and_the_bone_of_one_of_its_ends():
    from mbuild.core.model import Muscle, Waypoint
    from mbuild.stages.hindlimb import check_extra

    mg = Muscle("R_MG", 1.0, 0.01, 0.01, 0.0, 0.1, [Waypoint("RFemur", np.zeros(3)), Waypoint("RTarsus", np.zeros(3))])
    check_extra({"MG": ["RTarsus", "RFemur"]}, [mg], "r.yaml")
    with pytest.raises(MbuildError, match="no hindlimb muscle 'XX'") as e:
        check_extra({"XX": ["RTarsus"]}, [mg], "r.yaml")
    assert e.value.file == "r.yaml" and e.value.key == "hindlimb.via_point_fit.extra.XX"
    with pytest.raises(MbuildError, match="'RTibia' carries neither end of MG"):
        check_extra({"MG": ["RTibia"]}, [mg], "r.yaml")
