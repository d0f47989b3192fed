"""What the analyses and the report write: CSV tables and PNG figures, byte-stable."""

from __future__ import annotations

import csv
import io
from pathlib import Path

from mbuild.core.files import write_bytes, write_text

# muscles by group (RGBA), one definition for the MJCF's tendons, the renders and the viewer;
# anything else keeps a neutral red
MUSCLE_RGBA = {"forelimb": (0.95, 0.45, 0.05, 1.0), "hindlimb": (0.10, 0.40, 0.95, 1.0)}
OTHER_MUSCLE_RGBA = (0.85, 0.10, 0.10, 1.0)


def pyplot():
    """matplotlib's pyplot on the file-only Agg backend (no display needed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def png_bytes(fig, dpi: int = 100) -> bytes:
    """The figure as PNG without the software/date metadata that would make builds differ; closes it."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, metadata={"Software": None})
    pyplot().close(fig)
    return buf.getvalue()


def write_png(fig, path: Path, dpi: int = 100) -> None:
    write_bytes(path, png_bytes(fig, dpi))


def write_csv(rows: list[dict], path: Path, digits: int = 6) -> None:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: (f"{v:.{digits}g}" if isinstance(v, float) else v) for k, v in r.items()})
    write_text(Path(path), buf.getvalue())
