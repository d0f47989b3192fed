# The whole mouse with the hindlimb muscles natively wrapped (issue 8): as mouse.yaml, but the hindlimb's
# paths are Charles et al.'s own path points with his wrap objects, carried onto this model's bones with
# the registration, instead of the paper's via-point polylines. Fig. 6 is then reported from OpenSim and
# MuJoCo side by side.
schema: mbuild-recipe/1
extends: mouse.yaml
name: mouse-wrapping
description: >-
  The whole-body mouse with natively wrapped hindlimb muscles (Charles et al.'s wrap objects on this
  model's bones).
hindlimb:
  # Charles et al.'s 42 right-hindlimb muscles carried onto this model's bones (paper §II-C2a):
  # landmark registration per bone (sources/landmarks/), refined by ICP and a thin-plate-spline warp;
  # wrapping replaced by via points fitted to the wrapped muscles' moment arms (or kept, `paths`);
  # l_opt and l_slack scaled from Charles's (`scaling`); mirrored onto the left. Thigh lengths from
  # the paper's Fig. 6.
  reference: charles-hindlimb/charles_hindlimb.osim
  refine: icp
  # then a thin-plate-spline warp onto this model's bone surface (the joint centres held), so that
  # the points follow the shape where one affine map per bone cannot (this model's ilium is short
  # against Charles's, its ischium long); origins and insertions then put on the bone's surface
  warp: thin_plate_spline
  attachments: on_surface
  via_points: fit
  # as mouse.yaml (the reasons are there): the via-point paths give l_opt and l_slack, and the
  # muscles that do not wrap in Charles's model (TA, ...) keep their fitted path points here too
  via_point_fit: {bound: 0.003, path_points: true, extra: {MG: [RTarsus]}}
  # Charles's path points and wrap objects, carried onto the bones with the registration and exported
  # natively (OpenSim wrap objects; MuJoCo wrapping geoms with side sites); l_opt and l_slack are
  # those of the via-point paths, whose fit holds their lengths near the wrapped ones
  paths: wrapping
  grid: 5
  # l_opt and l_slack: Charles's, both scaled by the muscle's own l_mt ratio (this path against
  # Charles's wrapped one over the grid). Table 2 keeps Charles's l_slack / l_opt in 40 of 42 muscles
  # (all but SOL and EHL), which is what this scaling does; Modenese's least squares (`modenese`,
  # Appendix B) splits the length change by this model's moment arms instead and lands at a median
  # 23 % / 18 % from Table 2 (both are in the report)
  scaling: l_mt_ratio
  thigh_length: {reference: 0.01625, model: 0.0245}
  mirror: true
