"""The conversion's physics choices: data with a default and the reason for it, written into every
conversion recipe (each with its reason as a YAML comment) and read back from it by `mbuild build`."""

from __future__ import annotations

from dataclasses import dataclass, fields

# name -> (default, why): the why is the comment above the key in recipe.yaml
CHOICES = {
    "min_mass": (1e-4, "kg given to a body with no mass: engines refuse massless moving bodies, OpenSim "
                       "allows them"),
    "min_inertia": (1e-9, "kg m^2, floor on each principal moment of a body with no (or a degenerate) "
                          "inertia, for the same reason"),
    "min_dof_inertia": (1e-4, "kg m^2 (kg for a slide): each MuJoCo DoF's inertia is raised to this by "
                              "armature; kinematic chains of massless bodies (the wrist model) cannot be "
                              "stepped at min_inertia under muscle forces"),
    "carrier_armature_per_n": (1e-5, "kg per newton of the muscle's F_max, armature of a path point "
                                     "carrier's slides: they bear the muscle's force through their "
                                     "equalities, and this keeps their acceleration below 1e5 m/s^2 so "
                                     "MuJoCo holds them (with the carrier's min_mass alone it diverges)"),
    "coupling_degree": (4, "degree (1-4) of the polynomials fitted to coupled axes, coordinate couplers "
                           "and moving path points: MuJoCo's joint equality takes degree 4 at most, and "
                           "a lower one fits worse (the fit errors are under found.couplings)"),
    "limits": ("clamped", "the coordinates that MuJoCo limits. clamped = those with a "
                          "CoordinateLimitForce (at its limits) or clamped in OpenSim (at their range), as "
                          "OpenSim enforces no other range; range = every coordinate, at its "
                          "CoordinateLimitForce limits or its range; none = none. solreflimit is "
                          "MuJoCo's default (0.02 s, 1): the model states no limit stiffness"),
    "conditional_path_points": ("fit", "fit = a point active over part of its coordinate's range sits "
                                       "on a massless carrier body whose slides follow the coordinate by "
                                       "polynomials fitted to OpenSim's moment arms (degree 4, "
                                       "mbuild/convert/paths.py); fixed = a fixed site over the whole "
                                       "range (MuJoCo cannot switch a site off). A point active over the "
                                       "whole range, or on a wrapped muscle, is a fixed site either way"),
    "moving_path_points": ("carrier", "carrier (the only way): a site on a massless carrier body "
                                      "<muscle>_<point> whose three slides follow the point's coordinate "
                                      "by fitted polynomials (joint equalities), moving as in OpenSim to "
                                      "the fit's error"),
    "locked": ("equality", "equality (the only way): a locked coordinate is held at its default value "
                           "by a MuJoCo joint equality"),
    "contact_impact_speed": (1.0, "m/s, the impact speed at which each contact force's nonlinear law "
                                  "(Hunt-Crossley, elastic foundation) is matched by MuJoCo's linear "
                                  "contact spring: the same peak force and restitution there "
                                  "(mbuild/inputs/osim_forces.py); 1 m/s is a 5 cm drop, a landing's order"),
}
# the values each may take: mbuild/schema/conversion.schema.json


@dataclass(frozen=True)
class Choices:
    min_mass: float = CHOICES["min_mass"][0]
    min_inertia: float = CHOICES["min_inertia"][0]
    min_dof_inertia: float = CHOICES["min_dof_inertia"][0]
    carrier_armature_per_n: float = CHOICES["carrier_armature_per_n"][0]
    coupling_degree: int = CHOICES["coupling_degree"][0]
    limits: str = CHOICES["limits"][0]
    conditional_path_points: str = CHOICES["conditional_path_points"][0]
    moving_path_points: str = CHOICES["moving_path_points"][0]
    locked: str = CHOICES["locked"][0]
    contact_impact_speed: float = CHOICES["contact_impact_speed"][0]

    def as_dict(self) -> dict:
        return {f.name: getattr(self, f.name) for f in fields(self)}


DEFAULT = Choices()
assert list(DEFAULT.as_dict()) == list(CHOICES)
