"""Floor 2: reading what comes in (recipes and their checks, the sources manifest and cache, the
paper's tables, SDF and OpenSim readers, conversion choices). Imports core only; runs no stage."""
