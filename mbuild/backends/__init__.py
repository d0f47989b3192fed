"""Floor 2: the writers (URDF + sidecar, MJCF, .osim). Each takes the IR (and what the pipeline
stored in it) and writes files; it imports core only, never another writer, a stage or an engine."""
