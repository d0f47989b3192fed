"""Engine adapters: the only modules that import a simulator."""
