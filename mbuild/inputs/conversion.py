"""The conversion recipe (`recipe.yaml`): the source model (path and sha256), the physics choices
with their reasons as comments, and what the conversion made of the model (`found`). `mbuild
convert` writes it; `mbuild build` reads it back (source and choices) and converts again.

The source path is relative to the data root (`root: data`: --data, else $MBUILD_DATA, else
../shared/data) when the model lies under it, else relative to the recipe's own folder (`root:
recipe`), so a recipe keeps working when moved with its folder (or anywhere, for a model under the
data root)."""

from __future__ import annotations

import json
import os
import textwrap
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from pathlib import Path

import yaml

from mbuild.inputs import check
from mbuild.core.errors import MbuildError
from mbuild.inputs.sources import data_root, sha256
from mbuild.inputs.choices import CHOICES, DEFAULT, Choices
from mbuild.inputs.recipe import check_schema

SCHEMA = "mbuild-osim-conversion/1"
HEADER = """\
# The conversion recipe of an OpenSim model, written by `mbuild convert`. `mbuild build recipe.yaml
# --out DIR` converts the model again with these choices into DIR (the same files as `mbuild convert`):
# edit a choice and rebuild. `found` is what the conversion made of the model: rewritten by every
# conversion, never read.
"""
SOURCE_COMMENT = ("the model, checked against its sha256: `osim` is under the data root (--data, else "
                  "$MBUILD_DATA, else ../shared/data) for root: data, else relative to this file's folder "
                  "(root: recipe)")
GRAVITY_COMMENT = "m/s^2 in ground, the model's own (OpenSim models are y-up), for every output"


@lru_cache(maxsize=1)
def schema() -> dict:
    return json.loads(resources.files("mbuild").joinpath("schema/conversion.schema.json").read_text())


@dataclass
class Recipe:
    """What a build takes from a conversion recipe."""

    path: Path
    osim: Path
    name: str
    gravity: list[float] | None
    choices: Choices
    source_root: str  # data | recipe


def _comment(text: str, indent: str) -> str:
    return "".join(f"{indent}# {line}\n" for line in textwrap.wrap(text, 100 - len(indent) - 2))


def _yaml(obj, indent: str = "", flow=False) -> str:
    text = yaml.safe_dump(obj, sort_keys=False, default_flow_style=flow, width=100)
    return "".join(indent + line + "\n" for line in text.splitlines())


def source_entry(osim_path: Path, recipe_dir: Path, data: str | None = None, prefer: str | None = None) -> dict:
    """{osim, root, sha256} of the model for a recipe in `recipe_dir` (see the module's rule);
    `prefer` "recipe" keeps a path relative to the recipe even for a model under the data root."""
    osim_path = Path(osim_path).resolve()
    try:
        root = data_root(data) if prefer != "recipe" else None
    except MbuildError:  # no data root on this machine: the recipe's folder it is
        root = None
    if root is not None and osim_path.is_relative_to(root):
        where, rel = "data", osim_path.relative_to(root).as_posix()
    else:
        where, rel = "recipe", Path(os.path.relpath(osim_path, Path(recipe_dir).resolve())).as_posix()
    return {"osim": rel, "root": where, "sha256": sha256(osim_path)}


def dump(name: str, source: dict, gravity, choices: Choices, found: dict) -> str:
    """The recipe's text: YAML with each choice's reason as a comment above it."""
    out = HEADER + _yaml({"schema": SCHEMA, "name": name})
    out += _comment(SOURCE_COMMENT, "") + _yaml({"source": source})
    if gravity is not None:
        out += _comment(GRAVITY_COMMENT, "") + _yaml({"gravity": [float(g) for g in gravity]}, flow=None)
    out += "choices:\n"
    for key, value in choices.as_dict().items():
        out += _comment(CHOICES[key][1], "  ") + _yaml({key: value}, "  ")
    return out + _yaml({"found": found})


def is_conversion(path: Path) -> bool:
    """Whether the YAML file at `path` declares the conversion recipe's schema (else it is another
    kind of recipe, e.g. the mouse's, or not a recipe at all: its own reader says so)."""
    try:
        doc = check.read_yaml(Path(path), "recipe")
    except MbuildError:
        return False
    return isinstance(doc, dict) and doc.get("schema") == SCHEMA


def load(path: Path, data: str | None = None) -> Recipe:
    """Reads and checks a conversion recipe: the schema, finite numbers, the source model found and
    unchanged (sha256)."""
    path = Path(path)
    doc = check.read_yaml(path, "recipe")
    if not isinstance(doc, dict):
        raise MbuildError("not a recipe: expected a mapping of keys", file=path)
    check_schema(doc, schema(), path)
    check.check_numbers({k: v for k, v in doc.items() if k != "found"}, path)
    src = doc["source"]
    if src["root"] == "data":
        base = data_root(data)
        check.data_path(src["osim"], base, str(path), "source.osim", "source model")
    else:
        base = path.resolve().parent
    osim = (base / src["osim"]).resolve()
    where = f"under the data root {base}" if src["root"] == "data" else f"relative to the recipe's folder {base}"
    if not osim.is_file():
        raise MbuildError(f"source model not found: {osim} ({src['osim']!r} {where})", file=path,
                          key="source.osim")
    digest = sha256(osim)
    if digest != src["sha256"]:
        raise MbuildError(f"source model {osim} has changed since the recipe was written: sha256 {digest}, "
                          f"the recipe expects {src['sha256']} (convert it again with `mbuild convert`, or "
                          "set source.sha256 if the change is meant)", file=path, key="source.sha256")
    given = doc["choices"]
    # a choice left out takes its default; numbers as the defaults' types (YAML writes 1 for 1.0)
    choices = Choices(**{k: type(v)(given.get(k, v)) for k, v in DEFAULT.as_dict().items()})
    return Recipe(path, osim, doc["name"], doc.get("gravity"), choices, src["root"])
