"""OpenSim engine for `mbuild simulate`: load `<folder>/<name>.osim`, start from its default state (the
rest pose) with the lowest contact sphere `drop` above the floor, and integrate forward with
opensim.Manager in chunks, muscles driven by a PrescribedController each.

The integrator settings are the ones the back end recorded from the recipe's `simulation.opensim`
(mbuild.backends.osim.read_settings); keyword options override them (method, accuracy, min_step, max_step,
drop, chunk)."""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from mbuild.core.errors import MbuildError
from mbuild.apps.simulate import Excitation, Result, model_file
from mbuild.backends.osim import DEFAULTS, read_settings
from mbuild.inputs.osim_forces import body_named, owned

SETTLE_S = 0.05  # limit excursions are counted after this time (the drop's first impact)
METHODS = ("CPodes", "ExplicitEuler", "RungeKutta2", "RungeKutta3", "RungeKuttaFeldberg", "RungeKuttaMerson",
           "SemiExplicitEuler2", "Verlet")


def _quiet():
    import opensim

    opensim.Logger.setLevelString("error")
    try:
        opensim.Logger.removeFileSink()
    except Exception:  # older bindings
        pass
    return opensim


def _vec(v) -> np.ndarray:
    return np.array([v.get(i) for i in range(v.size())])


class _Probe:
    """What the Result needs, read from a realized state."""

    def __init__(self, osim, model, root: str | None):
        self.osim, self.model = osim, model
        self.coords = [model.getCoordinateSet().get(i) for i in range(model.getCoordinateSet().getSize())]
        self.free = {c.getName() for c in self.coords if root and c.getName().startswith(f"{root}_")
                     and c.getJoint().getConcreteClassName() == "FreeJoint"}
        self.limited = [c for c in self.coords if c.getName() not in self.free]
        self.bodies = owned(osim, model, "Body")  # a Body in the model's <components> too
        self.contacts = []
        fs = model.getForceSet()
        for i in range(fs.getSize()):
            f = fs.get(i)
            if f.getConcreteClassName() == "SmoothSphereHalfSpaceForce":
                self.contacts.append(osim.SmoothSphereHalfSpaceForce.safeDownCast(f))
        cg = model.getContactGeometrySet()
        self.spheres = [osim.ContactSphere.safeDownCast(cg.get(i)) for i in range(cg.getSize())
                        if cg.get(i).getConcreteClassName() == "ContactSphere"]
        self.root = body_named(osim, model, root) if root else None
        self.worst = (0.0, "")

    def limit_excess(self, state) -> tuple[float, str]:
        worst, name = 0.0, ""
        for c in self.limited:
            q = c.getValue(state)
            e = max(c.getRangeMin() - q, q - c.getRangeMax(), 0.0)
            if e > worst:
                worst, name = e, c.getName()
        return math.degrees(worst), name

    def sphere_heights(self, state) -> np.ndarray:
        """z of every contact sphere's lowest surface point in ground (negative: pressed into the floor)."""
        self.model.realizePosition(state)
        z = []
        for s in self.spheres:
            centre = s.getFrame().findStationLocationInGround(state, s.get_location())
            z.append(centre.get(2) - s.getRadius())
        return np.array(z)

    def lowest_sphere(self, state) -> float | None:
        return float(self.sphere_heights(state).min()) if self.spheres else None

    def contacts_on(self, state, threshold: float = 1e-4) -> int:
        """Spheres the floor pushes on with more than `threshold` N (the smooth Hertz force switches on
        over ~1/hertz_smoothing, so a loaded sphere may rest just above the plane)."""
        self.model.realizeVelocity(state)
        return int(sum(1 for f in self.contacts if f.getRecordValues(state).get(2) > threshold))

    def floor_force(self, state) -> float:
        """Total vertical force of the floor on the spheres, N."""
        self.model.realizeVelocity(state)
        # record values: the force on the sphere's body (x y z) in ground, its torque, then the floor's
        return float(sum(f.getRecordValues(state).get(2) for f in self.contacts))

    def speeds(self, state) -> float:
        self.model.realizeVelocity(state)
        v = [np.linalg.norm(_vec(b.getLinearVelocityInGround(state))) for b in self.bodies]
        return float(np.mean(v)) if v else float("nan")

    def root_height(self, state) -> float:
        if self.root is None:
            return float("nan")
        self.model.realizePosition(state)
        return float(self.root.getPositionInGround(state).get(2))


def simulate(folder: Path, seconds: float, excite: str | None = None, log=print, **options) -> Result:
    osim = _quiet()
    path = model_file(folder, ".osim", "OpenSim")
    recorded = read_settings(path)
    integ = {**DEFAULTS["integrator"], **recorded.get("integrator", {}),
             **{k: options[k] for k in ("method", "accuracy", "min_step", "max_step") if options.get(k) is not None}}
    if integ["method"] not in METHODS:
        raise MbuildError(f"unknown OpenSim integrator {integ['method']!r}; expected one of {', '.join(METHODS)}")
    drop = float(options.get("drop", 0.02))
    chunk = float(options.get("chunk", 0.005))
    activation = float(recorded.get("activation", 0.01))
    warnings: list[str] = []

    t0 = time.perf_counter()
    model = osim.Model(str(path))
    muscles = model.getMuscles()
    names = [muscles.get(i).getName() for i in range(muscles.getSize())]
    exc = Excitation(excite, names, rest=activation)
    # one PrescribedController per muscle (a piecewise-constant excitation table over the run)
    functions = []
    if names:
        period = exc.period if exc.kind == "random" else max(seconds, chunk)
        times = np.arange(0.0, seconds + period, period)
        for i, n in enumerate(names):
            ctrl = osim.PrescribedController()
            ctrl.setName(f"{n}_excitation")
            ctrl.addActuator(muscles.get(i))
            fn = osim.PiecewiseConstantFunction()
            for t in times:
                fn.addPoint(float(t), float(exc.at(float(t))[i]))
            ctrl.prescribeControlForActuator(n, fn)
            model.addController(ctrl)
            functions.append(fn)
    state = model.initSystem()
    root = None
    for j in owned(osim, model, "Joint"):
        if j.getConcreteClassName() == "FreeJoint":
            root = j.getChildFrame().findBaseFrame().getName()
    probe = _Probe(osim, model, root)
    # drop height: the lowest sphere `drop` above the floor, from the default (rest) state
    low = probe.lowest_sphere(state)
    if root and low is not None:
        tz = model.getCoordinateSet().get(f"{root}_tz")
        tz.setValue(state, tz.getValue(state) + drop - low)
    for i in range(muscles.getSize()):
        muscles.get(i).setActivation(state, float(exc.at(0.0)[i]))
    z_start = probe.root_height(state)

    manager = osim.Manager(model)
    # no recorded states: converting them to a table after every chunk made a 0.2 s run spend most
    # of its time copying, and recording alone doubles the cost; OpenSim's Python API exposes no
    # step counter, so the steps stay unknown (0)
    manager.setRecordStatesTrajectory(False)
    manager.setWriteToStorage(False)
    manager.setIntegratorMethod(getattr(osim.Manager, f"IntegratorMethod_{integ['method']}"))
    manager.setIntegratorAccuracy(float(integ["accuracy"]))
    manager.setIntegratorMinimumStepSize(float(integ["min_step"]))
    manager.setIntegratorMaximumStepSize(float(integ["max_step"]))
    state.setTime(0.0)
    manager.initialize(state)

    worst, worst_name, t, finite = 0.0, "", 0.0, True
    last_log = time.perf_counter()
    while t < seconds - 1e-12:
        t_next = min(seconds, t + chunk)
        try:
            state = manager.integrate(t_next)
        except Exception as e:  # OpenSim raises RuntimeError with SimTK's message
            warnings.append(f"integration failed at t={t * 1e3:.2f} ms: {str(e).splitlines()[0][:200]}")
            break
        probe.lowest_seen = min(getattr(probe, "lowest_seen", np.inf), probe.lowest_sphere(state) or np.inf)
        t = state.getTime()
        q, u = _vec(state.getQ()), _vec(state.getU())
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(u))):
            finite = False
            warnings.append(f"NaN or inf in the state at t={t * 1e3:.2f} ms")
            break
        if t >= SETTLE_S - 1e-12:
            e, n = probe.limit_excess(state)
            if e > worst:
                worst, worst_name = e, n
        if t_next - t > 1e-9:
            warnings.append(f"integrator stopped at t={t * 1e3:.3f} ms before {t_next * 1e3:.3f} ms")
            break
        if time.perf_counter() - last_log > 2.0 or t >= seconds - 1e-12:
            log(f"opensim: t = {t * 1e3:.1f} ms, {time.perf_counter() - t0:.1f} s wall")
            last_log = time.perf_counter()
    wall = time.perf_counter() - t0

    res = Result(engine="opensim", model=path.name, seconds=float(t), timestep=0.0, steps=0, wall_s=wall,
                 finite=finite, warnings=warnings,
                 max_limit_excess_deg=float(worst), worst_joint=worst_name)
    if finite:
        try:
            model.realizeAcceleration(state)
            res.kinetic_energy_J = float(model.calcKineticEnergy(state))
            res.mean_link_speed_m_s = probe.speeds(state)
            res.contacts = probe.contacts_on(state)
            res.extra["root height"] = f"{z_start * 1e3:.1f} -> {probe.root_height(state) * 1e3:.1f} mm"
            res.extra["floor force"] = f"{probe.floor_force(state):.3g} N (weight {model.getTotalMass(state) * 9.81:.3g} N)"
            res.data["floor_force_N"] = probe.floor_force(state)
            if probe.spheres:
                res.data["lowest_sphere_seen_m"] = float(probe.lowest_seen)
                res.extra["lowest sphere"] = (f"{probe.lowest_sphere(state) * 1e3:.3f} mm above the floor at the end, "
                                              f"{probe.lowest_seen * 1e3:.3f} mm lowest")
        except Exception as e:
            res.warnings.append(f"final state: {str(e).splitlines()[0][:200]}")
    res.extra["integrator"] = (f"{integ['method']}, accuracy {integ['accuracy']:g}, "
                               f"steps {integ['min_step']:g}..{integ['max_step']:g} s")
    res.extra["excitation"] = excite or f"off (activation {activation:g})"
    res.data["z_start_m"] = z_start
    res.data["z_end_m"] = probe.root_height(state) if finite else float("nan")
    res.extra["spheres"] = f"{len(probe.spheres)} contact spheres"
    res.data["spheres"] = len(probe.spheres)
    return res
