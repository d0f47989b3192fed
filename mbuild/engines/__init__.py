"""Floor 2: one adapter per simulator (OpenSim, MuJoCo, pybullet) and the worker process; the only
modules that load an engine for the stages and checks above."""
