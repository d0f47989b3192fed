"""mbuild: compile a whole-body musculoskeletal mouse model into URDF, MJCF and OpenSim."""

__version__ = "0.1.0"
