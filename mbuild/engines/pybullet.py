"""The pybullet adapter: the module, imported without its banner. pybullet's C code prints
"pybullet build time: ..." on stderr (fd 2, from C, so Python's sys.stderr cannot catch it) when
it is first imported, in the middle of mbuild's output; fd 2 points at /dev/null around that import."""

from __future__ import annotations

import ctypes
import os
import sys


def quiet_pybullet():
    """The pybullet module, imported on first use (most commands never need it) with no banner."""
    if "pybullet" in sys.modules:
        return sys.modules["pybullet"]
    sys.stderr.flush()
    saved, null = os.dup(2), os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 2)
        try:
            import pybullet
        finally:
            ctypes.CDLL(None).fflush(None)  # nothing of the banner may follow once fd 2 is back
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(null)
    return pybullet


def connect(mode=None, **kwargs) -> int:
    """pybullet.connect(mode, **kwargs), DIRECT by default; the client id."""
    pb = quiet_pybullet()
    return pb.connect(pb.DIRECT if mode is None else mode, **kwargs)
