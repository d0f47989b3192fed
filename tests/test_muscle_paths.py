"""Muscle paths on the tiny arm: analytic dl/dq against finite differences and against OpenSim and
MuJoCo; mirroring; bad muscle input."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from conftest import tiny_recipe
from mbuild.apps import build
from mbuild.inputs import recipe
from mbuild.stages import pipeline
from mbuild.core.kinematics import Kinematics, MusclePaths
from mbuild.inputs.sources import sha256
from mbuild.stages import inertia
from mbuild.validate import muscles as check
from mbuild.report.validation import MUSCLE_TOLERANCE
from test_errors import assert_clean_failure, run

MUSCLES = {
    "muscles": {
        "RIGHT_HIND_FLEX": {"f_max": 0.5, "l_opt": 0.01, "pennation": 15.0, "v_max": 10.0, "model": "millard_rt",
                            "waypoints": [[{"link": "Base"}, {"point": [0.004, 0.001, 0.004]}],
                                          [{"link": "Upper"}, {"point": [0.001, -0.012, 0.003]}],
                                          [{"link": "Upper"}, {"point": [0.0015, -0.026, 0.002]}],
                                          [{"link": "Lower"}, {"point": [0.0005, -0.008, 0.0015]}]]},
        "RIGHT_HIND_EXT": {"f_max": 0.3, "l_opt": 0.004, "pennation": 0.0,
                           "waypoints": [[{"link": "Upper"}, {"point": [-0.002, -0.02, -0.002]}],
                                         [{"link": "Tip"}, {"point": [0.0, -0.002, -0.001]}]]},
    }
}


def arm_with_muscles(tmp, muscles=MUSCLES, **entry):
    path = tmp / "data" / "muscles.yaml"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump(muscles))
    recipe_path = tiny_recipe(tmp, muscles=[{"source": "muscles.yaml", "prefix": "RIGHT_HIND_", "side": "R",
                                             "group": "hindlimb", "l_slack": "rest_pose", **entry}],
                              poses={"rest": {"Knee_flexion": -90.0, "Hip_flexion": 10.0}})
    manifest = tmp / "sources" / "manifest.yaml"
    doc = yaml.safe_load(manifest.read_text())
    doc["files"]["muscles.yaml"] = {"sha256": sha256(path)}
    manifest.write_text(yaml.safe_dump(doc))
    return recipe_path


def test_analytic_derivative_matches_finite_differences(tmp_path):
    model, _, _ = pipeline.load(arm_with_muscles(tmp_path), str(tmp_path / "data"))
    paths = MusclePaths(Kinematics(model), list(model.muscles.values()))
    Q = model.random_poses(7, seed=2)
    L, dL = paths.lengths_and_derivatives(Q)
    h = 1e-6
    for j in range(Q.shape[1]):
        dq = np.zeros(Q.shape[1])
        dq[j] = h
        fd = (paths.lengths(Q + dq) - paths.lengths(Q - dq)) / (2 * h)
        assert np.abs(fd - dL[:, :, j]).max() < 1e-10
    assert np.allclose(L, paths.lengths(Q))


def test_spanned_dofs_and_provisional_slack(tmp_path):
    model, _, _ = pipeline.load(arm_with_muscles(tmp_path), str(tmp_path / "data"))
    flex, ext = model.muscles["R_FLEX"], model.muscles["R_EXT"]
    assert model.spanned_dofs([w.body for w in flex.waypoints]) == ["Hip_rotation", "Hip_adduction",
                                                                     "Hip_flexion", "Knee_flexion"]
    assert model.spanned_dofs([w.body for w in ext.waypoints]) == ["Knee_flexion"]
    assert flex.v_max == pytest.approx(10.0 * flex.l_opt)
    rest = model.pose_vector(model.poses["rest"])
    L0 = MusclePaths(Kinematics(model), [flex]).lengths(rest)[0, 0]
    assert flex.l_slack == pytest.approx(L0 - flex.l_opt * math.cos(flex.pennation))
    assert "l_slack" in flex.provisional


def test_engines_agree_on_arm_muscles(tmp_path):
    model, doc, _ = pipeline.load(arm_with_muscles(tmp_path), str(tmp_path / "data"))
    inertia.compute(model, doc["inertia"])
    files = build.export_all(model, tmp_path / "out")
    assert (tmp_path / "out" / "arm.muscles.yaml").is_file()
    res = check.compare(model, files)
    assert res["pairs"] == 5
    for engine, e in res["engines"].items():
        for k, v in e.items():
            assert v["max"] <= MUSCLE_TOLERANCE[k], (engine, k, v)


def test_validation_worker_answers_as_the_build_process_and_passes_its_errors_on(tmp_path, monkeypatch):
    import pickle

    from mbuild.engines.worker import Background
    from mbuild.core.errors import MbuildError

    model, doc, _ = pipeline.load(arm_with_muscles(tmp_path), str(tmp_path / "data"))
    inertia.compute(model, doc["inertia"])
    files = build.export_all(model, tmp_path / "out")
    missing = {**files, "osim": tmp_path / "nowhere.osim"}
    answers = {}
    for jobs in ("1", "2"):
        monkeypatch.setenv("MBUILD_JOBS", jobs)
        with Background() as bg:
            good, bad = bg.submit(check.compare, model, files), bg.submit(check.compare, model, missing)
            answers[jobs] = good.result()
            with pytest.raises(Exception) as err:
                bad.result()
            answers[jobs, "error"] = (type(err.value), str(err.value))
    assert answers["1"] == answers["2"] == check.compare(model, files)
    assert answers["1", "error"] == answers["2", "error"] and "nowhere.osim" in answers["1", "error"][1]
    e = pickle.loads(pickle.dumps(MbuildError("expected a number", file="a.yaml", key="x.y")))
    assert (e.message, e.file, e.key, str(e)) == ("expected a number", "a.yaml", "x.y", "a.yaml: x.y: expected a number")
    monkeypatch.setenv("MBUILD_JOBS", "zero")
    with pytest.raises(MbuildError, match="MBUILD_JOBS"):
        Background()


def test_wrong_waypoint_in_export_is_caught(tmp_path):
    model, doc, _ = pipeline.load(arm_with_muscles(tmp_path), str(tmp_path / "data"))
    inertia.compute(model, doc["inertia"])
    w = model.muscles["R_FLEX"].waypoints[3]
    w.point = w.point + 0.001
    files = build.export_all(model, tmp_path / "out")
    w.point = w.point - 0.001
    res = check.compare(model, files)
    for engine, e in res["engines"].items():
        assert e["length_m"]["max"] > 1e-5 and e["length_m"]["where"].startswith("R_FLEX"), engine


BAD = {
    "unknown body": (lambda m: m["RIGHT_HIND_EXT"]["waypoints"][1][0].update(link="Femur"),
                     ["waypoint on unknown body 'Femur'", "muscles.RIGHT_HIND_EXT.waypoints[1]"]),
    "one waypoint": (lambda m: m["RIGHT_HIND_EXT"].update(waypoints=m["RIGHT_HIND_EXT"]["waypoints"][:1]),
                     ["at least two waypoints", "muscles.RIGHT_HIND_EXT.waypoints"]),
    "zero force": (lambda m: m["RIGHT_HIND_FLEX"].update(f_max=0.0), ["positive", "muscles.RIGHT_HIND_FLEX.f_max"]),
    "negative l_opt": (lambda m: m["RIGHT_HIND_FLEX"].update(l_opt=-0.01), ["positive", "l_opt"]),
    "pennation 90": (lambda m: m["RIGHT_HIND_FLEX"].update(pennation=90.0), ["pennation must be in [0, 90)"]),
    "unknown model": (lambda m: m["RIGHT_HIND_FLEX"].update(model="hill_2025"), ["unknown muscle model 'hill_2025'"]),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_muscle_input(tmp_path, case):
    from copy import deepcopy

    fn, needles = BAD[case]
    muscles = deepcopy(MUSCLES)
    fn(muscles["muscles"])
    recipe_path = arm_with_muscles(tmp_path, muscles)
    out = tmp_path / "out"
    res = run("build", recipe_path, "--data", tmp_path / "data", "--out", out)
    assert_clean_failure(res, "muscles.yaml", *needles, out=out)


def test_limit_torque_matches_opensim_coordinate_limit_force():
    """The pybullet runtime's limit law against OpenSim's CoordinateLimitForce on one coordinate."""
    from mbuild.apps.runtime.pybullet_limits import limit_torque
    from mbuild.engines.opensim import quiet_opensim

    osim = quiet_opensim()
    model = osim.Model()
    body = osim.Body("b", 1.0, osim.Vec3(0), osim.Inertia(1, 1, 1))
    model.addBody(body)
    joint = osim.PinJoint("j", model.getGround(), body)
    model.addJoint(joint)
    K, B, tr = 0.01, 1e-4, math.radians(5)
    deg = math.pi / 180
    f = osim.CoordinateLimitForce("j_coord_0", 20.0, K * deg, -30.0, K * deg, B * deg, 5.0)
    model.addForce(f)
    state = model.initSystem()
    c = joint.getCoordinate()
    for q, qd in [(0.0, 0.0), (math.radians(21), 0.0), (math.radians(27), 0.3), (math.radians(-40), -0.2)]:
        c.setValue(state, q)
        c.setSpeedValue(state, qd)
        model.realizeVelocity(state)
        ours = limit_torque(q, qd, math.radians(-30), math.radians(20), K, B, tr)
        ref = f.calcLimitForce(state)
        assert ours == pytest.approx(ref, rel=1e-6, abs=1e-12), (q, qd)


def test_sobol_sensitivity_on_the_arm(tmp_path):
    from mbuild.analysis import sensitivity

    model, _, _ = pipeline.load(arm_with_muscles(tmp_path), str(tmp_path / "data"))
    rows = sensitivity.analyse(model, n_nodes=9, n_base=512, ci_width=None)
    assert {(r["muscle"], r["dof"]) for r in rows} == {("R_FLEX", d) for d in
                                                      ("Hip_rotation", "Hip_adduction", "Hip_flexion", "Knee_flexion")} | {("R_EXT", "Knee_flexion")}
    for r in rows:
        assert -0.1 < r["P_WO"] + r["P_WI"] < 1.1
        assert -0.1 < r["f_max"] + r["l_opt"] + r["l_slack"] + r["pennation"] < 1.1
    assert rows == sensitivity.analyse(model, n_nodes=9, n_base=512, ci_width=None)  # seeded: the same twice
    sensitivity.write(rows, tmp_path / "sa")
    assert (tmp_path / "sa" / "sensitivity.png").is_file()


def test_appendix_c_inverts_the_equilibrium_and_lands_in_its_interval(tmp_path):
    from mbuild.core import muscle as hill
    from mbuild.stages import slack

    # forward: a tendon of slack length ls carrying the fibres' isometric force at l~_m
    l_opt, ls, a0 = 0.008, 0.006, math.radians(20)
    lm = np.array([0.7, 1.0, 1.3])
    sin_a = math.sin(a0) / lm
    cos_a = np.sqrt(1 - sin_a ** 2)
    f = (hill.active_force_length(lm) + hill.passive_force_length(lm)) * cos_a
    lmt = lm * l_opt * cos_a + ls * hill.tendon_length_for_force(f)
    assert np.allclose(slack.slack_from(lmt, lm, l_opt, a0), ls, rtol=1e-13)
    model, _, _ = pipeline.load(arm_with_muscles(tmp_path), str(tmp_path / "data"))
    est = slack.estimate(model, model.muscles["R_FLEX"])
    lo, hi = est["identifiable_interval_m"]
    assert lo <= est["l_slack_m"] <= hi and est["spread_m"] < 1e-4 * est["l_slack_m"]


def test_appendix_c_exact_solution_matches_a_brute_force_oracle():
    from mbuild.stages import slack

    rng = np.random.default_rng(3)
    for _ in range(50):  # the 1-D consensus against a dense scan of its objective
        lo = rng.uniform(0.0, 1.0, 4)
        hi = lo + rng.uniform(0.0, 0.6, 4)
        c = slack.consensus(lo, hi)
        cost = lambda x: ((np.clip(x, lo, hi) - x) ** 2).sum(axis=-1)  # noqa: E731
        scan = np.linspace(-0.1, 1.7, 20001)[:, None]  # the scan's points at once (a loop took 20 s)
        assert cost(c) <= cost(scan).min() + 1e-12
        if lo.max() <= hi.min():
            assert c == 0.5 * (lo.max() + hi.min())
    # eq. 18 itself, two lengths too far apart to agree: the exact optimum against a 2-D grid over l~_m
    l_opt, a0 = 0.008, math.radians(10)
    lmt = np.array([0.012, 0.024])
    est = slack.solve(lmt, l_opt, a0)
    assert est["identifiable_interval_m"] is None
    ls = slack.slack_from(lmt, np.array(est["norm_fibre_lengths"]), l_opt, a0)
    assert abs(ls.mean() - est["l_slack_m"]) < 1e-12
    g = np.linspace(0.6, 1.4, 801)
    per = slack.slack_from(lmt[:, None], g[None, :], l_opt, a0)
    brute = ((per[0][:, None] - per[1][None, :]) ** 2).min()
    assert (ls[0] - ls[1]) ** 2 <= brute * (1 + 1e-9)
    assert brute - (ls[0] - ls[1]) ** 2 < 1e-3 * brute  # and the grid gets close to it


def test_hindlimb_reference_not_in_manifest(tmp_path):
    recipe_path = tiny_recipe(tmp_path, hindlimb={"reference": "nowhere/charles.osim",
                                                  "thigh_length": {"reference": 0.016, "model": 0.024}})
    res = run("build", recipe_path, "--data", tmp_path / "data", "--out", tmp_path / "out")
    assert_clean_failure(res, "'nowhere/charles.osim' is not listed in the sources manifest", out=tmp_path / "out")


def test_hindlimb_schema_error(tmp_path):
    recipe_path = tiny_recipe(tmp_path, hindlimb={"reference": "x.osim", "thigh_length": {"reference": -1, "model": 0.02}})
    res = run("build", recipe_path, "--data", tmp_path / "data", "--out", tmp_path / "out")
    assert_clean_failure(res, "hindlimb.thigh_length.reference")


def test_path_moments_and_their_gradient_are_exact(tmp_path):
    """The via-point fit's moment arms (dl/dq through a pose map's chain rule, here a random one) are
    MusclePaths' own, and their gradient with respect to every waypoint is the finite difference's."""
    from mbuild.stages.viapoints import PathMoments

    model, _, _ = pipeline.load(arm_with_muscles(tmp_path), str(tmp_path / "data"))
    flex = model.muscles["R_FLEX"]
    Q = model.random_poses(6, seed=3)
    Jr = np.random.default_rng(4).normal(size=Q.shape)
    pm = PathMoments(model, [w.body for w in flex.waypoints], Q, Jr)
    x = np.array([w.point for w in flex.waypoints])
    m, L, dm, dL = pm(x)
    L_ref, dL_ref = MusclePaths(Kinematics(model), [flex]).lengths_and_derivatives(Q)
    assert np.abs(L - L_ref[:, 0]).max() < 1e-15
    assert np.abs(m - np.einsum("pd,pd->p", dL_ref[:, 0], Jr)).max() < 1e-15
    h = 1e-7
    for w in range(len(x)):
        for i in range(3):
            step = np.zeros_like(x)
            step[w, i] = h
            (mp, Lp), (mn, Ln) = pm(x + step, grad=False), pm(x - step, grad=False)
            assert np.abs((mp - mn) / (2 * h) - dm[:, w, i]).max() < 1e-7 * max(1.0, np.abs(dm).max())
            assert np.abs((Lp - Ln) / (2 * h) - dL[:, w, i]).max() < 1e-7


def test_urdf_efforts_are_the_muscles_peak_moments_in_opensim(tmp_path):
    """Each URDF joint's effort is sum over muscles of F_max x peak |moment arm| over the DoF's
    range (others at zero), with OpenSim's computeMomentArm on the exported .osim as the oracle."""
    import opensim
    from lxml import etree

    model, doc, _ = pipeline.load(arm_with_muscles(tmp_path), str(tmp_path / "data"))
    inertia.compute(model, doc["inertia"])
    files = build.export_all(model, tmp_path / "out")
    efforts = {j.get("name"): float(j.find("limit").get("effort"))
               for j in etree.parse(str(files["urdf"])).getroot().findall("joint") if j.find("limit") is not None}
    osim = opensim.Model(str(files["osim"]))
    state = osim.initSystem()
    coords = osim.getCoordinateSet()
    muscles = osim.getMuscles()
    for name, effort in efforts.items():
        c = coords.get(name)
        expected = 0.0
        for k in range(muscles.getSize()):
            m = muscles.get(k)
            peak = 0.0
            for x in np.linspace(c.getRangeMin(), c.getRangeMax(), 21):
                for i in range(coords.getSize()):
                    coords.get(i).setValue(state, 0.0, False)
                c.setValue(state, float(x))
                peak = max(peak, abs(m.computeMomentArm(state, c)))
            expected += m.getMaxIsometricForce() * peak
        assert expected > 0.0  # every DoF of the arm is crossed by a muscle
        assert effort == pytest.approx(expected, rel=1e-5, abs=1e-12), name
