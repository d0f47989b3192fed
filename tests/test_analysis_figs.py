"""The paper's analyses (Figs 7, 9, 10, 11) on the real mouse: Fig. 7's cells and Fig. 11's zero
crossings against OpenSim on the built mouse.osim, the joint functions' names against the anatomy,
the batched attachment variants against the engine's own moved waypoints, the bootstrap against
SALib's, and the Sobol intervals below the bar at the N the analysis chose."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from mbuild.core import muscle as hill
from mbuild.inputs import recipe
from mbuild.stages import pipeline
from mbuild.analysis import fig7, fig10, fig11, sensitivity
from mbuild.analysis.sweeps import rest_pose
from mbuild.core.kinematics import Kinematics, MusclePaths
from mbuild.engines.opensim import quiet_opensim

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def model(data_root):
    return pipeline.load(REPO / "recipes" / "mouse.yaml", str(data_root))[0]


class OpenSimSweep:
    """mouse.osim at the rest pose, one coordinate swept: computeMomentArm and the equilibrated
    tendon force at a = 1."""

    def __init__(self, osim: Path, model):
        self.osim = quiet_opensim()
        self.om = self.osim.Model(str(osim))
        self.state = self.om.initSystem()
        self.coords = self.om.getCoordinateSet()
        self.rest = dict(zip(model.dof_names(), rest_pose(model)))
        self.model = model

    def __call__(self, muscle: str, dof: str, n: int, force: bool = True):
        d = next(x for x in self.model.dofs() if x.name == dof)
        for name, q in self.rest.items():
            self.coords.get(name).setValue(self.state, float(q), False)
        mu = self.om.getMuscles().get(muscle)
        c = self.coords.get(dof)
        arm, F = [], []
        for q in np.linspace(d.lower, d.upper, n):
            c.setValue(self.state, float(q), True)
            arm.append(mu.getGeometryPath().computeMomentArm(self.state, c))
            if force:
                mu.setActivation(self.state, 1.0)
                self.om.equilibrateMuscles(self.state)
                self.om.realizeDynamics(self.state)
                F.append(mu.getTendonForce(self.state))
        return np.array(arm), np.array(F)


@pytest.fixture(scope="module")
def opensim_sweep(built_mouse, model):
    return OpenSimSweep(built_mouse / "mouse.osim", model)


CELLS = [("R_RF", "RHip_flexion"), ("R_GA", "RKnee_flexion"), ("R_TA", "RAnkle_flexion"),
         ("R_TBO", "RElbow_flexion"), ("R_ECRL", "RWrist_adduction"), ("R_BBL", "RShoulder_adduction")]


def test_fig7_cells_are_opensims_maxima(model, opensim_sweep):
    n = 13
    rows = fig7.compute(model, n=n, curves=hill.OPENSIM_CURVES, muscles=[model.muscles[m] for m, _ in CELLS])
    for muscle, dof in CELLS:
        arm, F = opensim_sweep(muscle, dof, n)
        cells = {r["direction"]: r for r in rows if r["muscle"] == muscle and r["dof"] == dof}
        for sign, key in ((1.0, "+"), (-1.0, "-")):
            a, t = sign * arm, sign * F * arm
            assert cells[key]["acts"] == (a.max() > 1e-9), (muscle, dof, key)
            assert cells[key]["max_moment_arm_m"] == pytest.approx(max(a.max(), 0.0), rel=1e-7, abs=1e-12)
            if cells[key]["acts"]:
                assert cells[key]["max_moment_Nm"] == pytest.approx(t.max(), rel=1e-6, abs=1e-12), (muscle, dof, key)
    assert any(not r["acts"] for r in rows)  # some grey cells among them: the check above saw both kinds


# muscle -> the function anatomy gives it (the textbooks', not the model's); each DoF's positive
# direction was named from some of these (fig7.POSITIVE), so a renamed or flipped DoF fails here
ANATOMY = {"R_VL": "knee extension", "R_VM": "knee extension", "R_ST": "knee flexion", "R_SM": "knee flexion",
           "R_ILI": "hip flexion", "R_PMA": "hip flexion", "R_QF": "hip extension", "R_AL": "hip adduction",
           "R_TA": "ankle dorsiflexion", "R_SOL": "ankle plantarflexion", "R_BRA": "elbow flexion",
           "R_TBM": "elbow extension", "R_TBO": "elbow extension", "R_ECRL": "wrist extension", "R_FCU": "wrist flexion"}


def test_joint_functions_follow_the_anatomy(model):
    rows = fig7.compute(model, n=25, muscles=[model.muscles[m] for m in ANATOMY])
    for muscle, function in ANATOMY.items():
        cells = {r["function"]: r for r in rows if r["muscle"] == muscle}
        joint = function.split()[0]
        other = next(f for f in cells if f.startswith(joint) and f != function
                     and cells[f]["dof"] == cells[function]["dof"])
        assert cells[function]["max_moment_arm_m"] > cells[other]["max_moment_arm_m"], (muscle, function)


def test_fig11_zero_crossings_are_opensims_sign_changes(model, opensim_sweep):
    n = 61
    _, zeros = fig11.compute(model, n=n)
    assert zeros, "the hip flexors have zero crossings (paper Fig. 11)"
    for dof, short in fig11.PANELS:
        d = next(x for x in model.dofs() if x.name == dof)
        grid = np.degrees(np.linspace(d.lower, d.upper, n))
        for s in short:
            name = f"R_{s}"
            arm, _ = opensim_sweep(name, dof, n, force=False)
            changes = np.flatnonzero(np.sign(arm[:-1]) * np.sign(arm[1:]) < 0)
            ours = [z for z in zeros if z["muscle"] == name and z["dof"] == dof]
            assert len(ours) == len(changes), (name, dof)
            for z, k in zip(ours, changes):
                assert grid[k] <= z["angle_deg"] <= grid[k + 1], (name, z)
                plus = fig7.functions(dof)[0]
                assert (z["from"] == plus) == (arm[k] > 0), (name, z)


def test_attachment_variants_are_the_moved_waypoints(model):
    kin = Kinematics(model)
    names = model.dof_names()
    X = np.array(sensitivity.samples("geometry", 16))[:24]
    for muscle in ("R_GA", "R_EDL", "R_PMA", "R_TBL"):
        m = model.muscles[muscle]
        paths = MusclePaths(kin, [m])
        for dof in sensitivity.span(model, m)[:3]:
            col = names.index(dof)
            seg = sensitivity.crossing_segment(paths, col)
            Q, _ = sensitivity.range_nodes(model, dof, 5)
            fast = sensitivity.perturbed_arms(kin, m, col, seg, Q, X)
            base = paths.local.copy()
            for s, x in enumerate(X):
                paths.local[:] = base
                paths.local[seg[0]] += x[:3]
                paths.local[seg[1]] += x[3:]
                slow = -paths.lengths_and_derivatives(Q)[1][:, 0, col]
                assert np.abs(fast[s] - slow).max() < 1e-15, (muscle, dof, s)
            paths.local[:] = base


def test_bootstrap_is_salibs(model):
    from SALib.analyze import sobol

    kin = Kinematics(model)
    m = model.muscles["R_GA"]
    col = model.dof_names().index("RHip_flexion")
    seg = sensitivity.crossing_segment(MusclePaths(kin, [m]), col)
    Q, w = sensitivity.range_nodes(model, "RHip_flexion", 8)
    Y = np.sqrt(sensitivity.perturbed_arms(kin, m, col, seg, Q, np.array(sensitivity.samples("geometry", 256))) ** 2 @ w)
    ref = sobol.analyze(sensitivity.GEOMETRY, Y, calc_second_order=False, conf_level=0.95, seed=3)
    S1, conf = sensitivity.first_order(sensitivity.GEOMETRY, Y, seed=3)
    assert np.array_equal(S1, ref["S1"])
    assert np.allclose(conf, ref["S1_conf"], rtol=1e-9, atol=1e-14)


def test_sobol_intervals_are_below_the_bar_at_the_chosen_n(model):
    muscles = ["R_AN", "R_TBM"]
    rows = sensitivity.analyse(model, muscles=muscles)
    assert {r["muscle"] for r in rows} == set(muscles)
    for r in rows:
        for name in sensitivity.GEOMETRY["names"] + sensitivity.PARAMETERS["names"]:
            assert 2 * r[f"S1_{name}_conf"] < sensitivity.CI_WIDTH, (r["muscle"], r["dof"], name)
        assert min(r["n_geometry"], r["n_parameters"]) >= sensitivity.N_BASE
    # the bar is not met for free: at the old default N = 128 some interval is wider
    coarse = sensitivity.analyse(model, muscles=muscles, n_base=128, ci_width=None)
    assert max(r["max_ci_width"] for r in coarse) > sensitivity.CI_WIDTH


def test_figures_write_png_and_csv(model, tmp_path):
    for mod, files in ((fig7, ["fig7.png", "fig7.csv"]), (fig11, ["fig11.png", "fig11.csv", "fig11_curves.csv"])):
        summary = mod.make(model, tmp_path, progress=None)
        json.dumps(summary)
        for f in files:
            assert (tmp_path / f).stat().st_size > 0, f
    summary = fig10.make(model, tmp_path, muscle="R_GA")
    assert summary["dofs"] == ["RHip_rotation", "RHip_adduction", "RHip_flexion", "RKnee_flexion"]
    # the paper's reading of Fig. 10: hip flexion and adduction move most with P_WO, the knee with P_WI
    spread = summary["max_moment_arm_spread_m"]
    assert spread["RHip_flexion"]["P_WO"] > spread["RHip_flexion"]["P_WI"]
    assert spread["RKnee_flexion"]["P_WI"] > spread["RKnee_flexion"]["P_WO"]
