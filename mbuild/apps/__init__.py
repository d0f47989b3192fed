"""Applications: what the mbuild commands run."""
