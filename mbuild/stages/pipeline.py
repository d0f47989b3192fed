"""The pass order, in one place (as LLVM's pass manager owns its pipeline): which stage runs on the IR
when, for a recipe (`load`, then `finish`) and for a third-party OpenSim model (`read_osim`, then
`finish_conversion`). Each pass takes the IR and returns it changed in place, with a typed result
where it measures something; the writers then only write.

Recipe:  read + checks (inputs.recipe.prepare) -> forelimb muscles -> hindlimb (register, transfer,
         via points, scale) -> standing rest pose -> rest stretch bound -> reduce (weld DoFs)  [load]
         -> inertia -> trunk springs -> contact spheres -> MuJoCo wrap plan      [finish]
OpenSim: read through OpenSim's API (inputs.osim) -> conditional path points fit [read_osim]
         -> MuJoCo wrap plan                                                     [finish_conversion]"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from mbuild.core.errors import MbuildError
from mbuild.core.model import Model
from mbuild.core.wrapplan import Plan
from mbuild.inputs import osim as osim_reader
from mbuild.inputs import recipe as recipe_mod
from mbuild.inputs.choices import DEFAULT, Choices
from mbuild.inputs.sources import Manifest
from mbuild.engines import mujoco as mj
from mbuild.stages import contacts, hindlimb, inertia, muscles, reduce, rest_stretch, springs, stance, subject_scale, wrapfit
from mbuild.stages.conditional import fit_conditional


@dataclass
class Finished:
    """What the late passes measured, for the writers and the report."""
    inertia: dict = field(default_factory=dict)  # the inertia stage's summary
    wrap_plan: Plan = field(default_factory=Plan)  # how wrapped muscles' MuJoCo tendons wrap


def load(path: Path, data: str | None = None, log=None) -> tuple[Model, dict, Manifest]:
    """Recipe file -> (IR after the muscle passes, raw recipe, manifest with the data root)."""
    path = Path(path)
    model, doc, manifest, _ = recipe_mod.prepare(path, data)
    if doc.get("scale"):
        # a subject's own segment sizes, before every pass that reads the geometry
        subject_scale.apply(model, doc["scale"], str(path))
    if doc.get("muscles"):
        muscles.load(model, doc["muscles"], manifest, str(path))
    if doc.get("hindlimb"):
        found, report = hindlimb.build(model, doc["hindlimb"], manifest, doc["bodies"], log, file=str(path))
        for m in found:
            if m.name in model.muscles:
                raise MbuildError(f"duplicate muscle {m.name!r}", file=str(path), key="hindlimb")
            model.muscles[m.name] = m
        model.reports.hindlimb = report
    if doc.get("stance"):
        # the standing rest pose, before the rest-length bound: the muscles' lengths at rest are the
        # standing animal's
        model.reports.stance = stance.solve(model, doc["stance"], file=str(path), log=log or (lambda s: None))
    if model.muscles and doc.get("muscle_lengths", {}).get("max_at_rest"):
        model.reports.rest_stretch = rest_stretch.bound(model, doc["muscle_lengths"]["max_at_rest"])
    if doc.get("reduce"):
        # welds DoFs last: the muscle stages (registration, pose maps, scaling) see the whole skeleton,
        # and muscles reference bodies only, so welding leaves them as they are
        model.reports.reduce = reduce.apply(model, doc["reduce"], model.poses.get("rest", {}), str(path))
    return model, doc, manifest


def finish(model: Model, doc: dict, log=print, progress=None) -> Finished:
    """The passes after the muscles: inertia (into the IR), the contact spheres (into the IR) and the
    MuJoCo wrap plan (returned, for the MJCF writer)."""
    log(f"inertia: {doc['inertia']['method']} at {doc['inertia'].get('density', 1000.0)} kg/m^3")
    summary = inertia.compute(model, doc["inertia"], progress=progress)
    trunk = (doc.get("simulation") or {}).get("trunk_springs")
    if trunk:  # the springs' loads and damping need the inertias
        model.reports.trunk_springs = springs.derive(
            model, trunk, float(doc["simulation"].get("mujoco", {}).get("min_inertia", 0.0)))
    return Finished(summary, writer_passes(model))


def prepare_writers(model: Model) -> Model:
    """What the writers read and no source gives: a floating model's contact spheres, and MuJoCo's
    muscle fpmax (fitted to the paper's passive curve by MuJoCo's own curve)."""
    contacts.place(model)
    model.mujoco_fpmax = mj.fitted_fpmax(((model.simulation or {}).get("mujoco") or {}).get("fpmax_fit_range"))
    return model


def writer_passes(model: Model, say=lambda s: None) -> Plan:
    """The passes every model goes through before the writers (a recipe's after inertia, a
    conversion's after reading): `prepare_writers`, then the MuJoCo wrap plan of its wrapped muscles
    (its progress to `say`)."""
    prepare_writers(model)
    return wrapfit.plan_for(model, say=say)


def read_osim(path: Path, warn=print, choices: Choices = DEFAULT):
    """An OpenSim model as IR through OpenSim's API, its conditional path points fitted onto carriers
    (the reader leaves them pending): (model, reader notes)."""
    model, notes = osim_reader.read(path, warn=warn, choices=choices)
    if notes.pending_conditional:
        opensim, osim, state, ch = notes.live
        try:
            fit_conditional(opensim, osim, state, model, notes.pending_conditional, notes, ch.min_mass,
                            ch.min_inertia, ch.carrier_armature_per_n)
            osim_reader.check_order(model)
        except MbuildError as e:
            if e.file is None:
                raise MbuildError(e.message, file=str(path), key=e.key) from None
            raise
    notes.live = None  # the OpenSim model is released here
    return model, notes


def finish_conversion(model: Model, say=lambda s: None) -> Plan:
    """The conversion's late passes (`writer_passes`: a converted model does not float, so it gets no
    contact spheres of mbuild's)."""
    return writer_passes(model, say)
