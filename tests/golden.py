"""The golden output list: sha256 of every file `mbuild build` writes for the shipped recipes (the
stamp aside: it hashes mbuild's own code) and `mbuild convert --no-validate` writes for the shared
OpenSim models. A change of layout must leave it as it is; a change meant to alter outputs
regenerates it, and says so in its commit:

    python tests/golden.py --update     (builds and converts into a temporary folder, ~2 min)
"""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
GOLDEN = REPO / "tests" / "data" / "outputs.sha256.json"
RECIPES = ("mouse", "mouse-pybullet", "mouse-wrapping")
SKIP = {".mbuild-stamp", "conversion.json"}  # the hash of mbuild's code; the conversion's paths and timings


def digest(folder: Path) -> dict[str, str]:
    """{relative POSIX path: sha256} of every file under `folder`, those in SKIP aside."""
    out = {}
    for p in sorted(folder.rglob("*")):
        if p.is_file() and p.name not in SKIP:
            out[p.relative_to(folder).as_posix()] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out


def shared_models(data_root: Path) -> dict[str, Path]:
    """Each shared OpenSim model that converts today, by folder name."""
    models = {}
    for d in sorted((data_root / "opensim-models").iterdir()):
        found = sorted(d.glob("*.osim"))
        if found:
            models[d.name] = found[0]
    return models


def produce(data_root: Path, base: Path) -> dict[str, dict[str, str]]:
    out = {}
    for r in RECIPES:
        dst = base / r
        subprocess.run([sys.executable, "-m", "mbuild.cli", "build", f"recipes/{r}.yaml", "--data", str(data_root),
                        "--out", str(dst)], cwd=REPO, check=True, capture_output=True)
        out[f"build/{r}"] = digest(dst)
    for name, osim in shared_models(data_root).items():
        dst = base / f"convert-{name}"
        res = subprocess.run([sys.executable, "-m", "mbuild.cli", "convert", str(osim), "--out", str(dst),
                              "--no-validate"], cwd=REPO, capture_output=True)
        if res.returncode == 0:
            out[f"convert/{name}"] = digest(dst)
    return out


if __name__ == "__main__":
    if "--update" not in sys.argv:
        sys.exit(__doc__)
    root = Path(sys.argv[sys.argv.index("--data") + 1]) if "--data" in sys.argv else REPO.parent / "shared" / "data"
    with tempfile.TemporaryDirectory() as tmp:
        GOLDEN.write_text(json.dumps(produce(root, Path(tmp)), indent=1, sort_keys=True) + "\n")
    print(f"wrote {GOLDEN}")
