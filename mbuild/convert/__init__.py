"""`mbuild convert`: an OpenSim model into the IR (through OpenSim's own API) and out through the back ends."""

from .run import TARGETS, convert, import_recipe  # noqa: E402,F401
