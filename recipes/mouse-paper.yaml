# The paper's released model: each bone's mass, centre of mass and inertia from the axis-aligned
# bounding box of its mesh (in the mesh frame) at 1000 kg/m^3, as the released files did (the paper's
# limitations section says so). No calibration: the 34.32 g total comes out of the boxes themselves.
schema: mbuild-recipe/1
extends: mouse.yaml
name: mouse-paper
description: The paper's released mouse model, with bounding-box inertias at water density.
inertia:
  method: bounding_box
  density: 1000.0
