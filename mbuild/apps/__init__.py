"""The applications behind the commands: build, convert, simulate, runtime, render, analyse."""
