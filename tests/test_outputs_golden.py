"""Every output of `mbuild build` (the shipped recipes) and `mbuild convert` (the shared OpenSim models)
is byte-identical to the golden list (tests/golden.py says how and when it is regenerated)."""

from __future__ import annotations

import json

import pytest

from conftest import CONVERSIONS
from golden import GOLDEN, digest, shared_models


def _compare(name: str, found: dict[str, str]) -> None:
    expected = json.loads(GOLDEN.read_text())[name]
    missing = sorted(set(expected) - set(found))
    extra = sorted(set(found) - set(expected))
    changed = sorted(k for k in set(expected) & set(found) if expected[k] != found[k])
    assert not (missing or extra or changed), (
        f"{name}: outputs differ from tests/data/outputs.sha256.json (regenerate with `python tests/golden.py "
        f"--update` only if the change is meant): changed {changed[:10]}, missing {missing[:10]}, new {extra[:10]}")


@pytest.mark.slow
@pytest.mark.parametrize("fixture", ["built_mouse", "built_mouse_pybullet", "built_mouse_wrapping"])
def test_build_outputs_are_golden(fixture, request):
    folder = request.getfixturevalue(fixture)
    _compare(f"build/{folder.name}", digest(folder))


@CONVERSIONS
@pytest.mark.slow
def test_convert_outputs_are_golden(data_root, conversion):
    golden = json.loads(GOLDEN.read_text())
    names = [k.split("/", 1)[1] for k in golden if k.startswith("convert/")]
    models = shared_models(data_root)
    assert names and set(names) <= set(models)
    for name in names:
        # the session's `mbuild convert --no-validate` (conftest: it asserts exit code 0), digested as written
        _, done = conversion(models[name])
        _compare(f"convert/{name}", done["digest"])
