"""Floor 1: the IR and what every floor above shares (kinematics, the muscle model, meshes, files,
the build stamp, errors). Imports nothing of mbuild above it."""
