"""examples/convert_figures.py: the README block comes from the validation results and replaces
what is between its markers (nothing else), the same every time."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import osim_synth
from mbuild.report.conversion import validate

REPO = Path(__file__).resolve().parents[1]


def _script():
    spec = importlib.util.spec_from_file_location("convert_figures", REPO / "examples" / "convert_figures.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_block_between_markers(tmp_path):
    from mbuild.apps.convert import convert

    fig = _script()
    osim_path = osim_synth.build("pin_offset", tmp_path)
    convert(osim_path, tmp_path / "out", to=("mjcf",), validate=False)
    r = validate(osim_path, tmp_path / "out" / "pin_offset.xml", None, n_poses=3, n_sweep=7, conversion_time=0.25)
    results = {"pin_offset": r, "broken": {"error": "file.osim: CustomJoint knee | bad\nfunction",
                                           "conversion_time_s": 0.0}}
    block = fig.block(results, {"other": r})
    c = r["counts"]
    assert f"| pin_offset | {c['bodies']} | {c['coordinates']} | {c['muscles']} | " \
           f"{c['pairs_within_bar']}/{c['pairs']} " in block
    assert "CustomJoint knee / bad function" in block  # one table cell: no bar, no line break
    assert "1/2 models converted" in block
    # the models beyond the distribution: a table of their own, after the totals, outside them
    assert block.index("1/2 models converted") < block.index("Beyond OpenSim's distribution") < block.rindex("| pin_offset |")
    readme = f"intro\n{fig.BEGIN}\nold table\n{fig.END}\noutro\n"
    once = fig.replace(readme, block)
    assert once.startswith("intro\n") and once.endswith("\noutro\n") and "old table" not in once
    assert fig.replace(once, block) == once
    assert fig.replace("no markers\n", block) == "no markers\n\n" + block + "\n"
