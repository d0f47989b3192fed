"""`mbuild simulate`: drop a built model from its rest pose onto a floor in one engine and measure what a
user checks before trusting a run: engine warnings, NaN, the worst excursion beyond a joint range,
contacts, the kinetic energy at the end and the realtime factor.

Each engine lives in its own module (`mujoco`, `pybullet`, `opensim`) with one function,
`simulate(folder, seconds, excitation, log) -> Result`; this module holds what they share."""

from __future__ import annotations

import importlib
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from mbuild.core.errors import MbuildError
from mbuild.core.files import matches
from mbuild.core.outfolder import stamp_doc
from mbuild.backends.osim import is_companion

MAX_SECONDS = 3600.0  # simulated time; longer runs are split by the caller (each reports progress)

ENGINES = ("mujoco", "pybullet", "opensim")
LIMIT_SLACK_DEG = 5.0  # a run whose joints went further than this beyond their ranges failed
FELL_HEIGHT = 0.5  # of the standing root height: below it at the end, the animal fell
FELL_TILT_DEG = 45.0  # the root tipped further than this from its standing orientation (heading aside): it fell


@dataclass
class Result:
    engine: str
    model: str  # the file simulated
    seconds: float  # simulated time reached
    timestep: float  # s (the file's own, or the integrator's mean step for variable-step engines)
    steps: int
    wall_s: float
    finite: bool = True
    warnings: list[str] = field(default_factory=list)
    max_limit_excess_deg: float = 0.0  # worst excursion beyond any joint range after the settling time
    worst_joint: str = ""
    contacts: int = 0  # at the end
    kinetic_energy_J: float = float("nan")  # at the end
    mean_link_speed_m_s: float = float("nan")  # at the end
    # what makes a finite, warning-free run a failure all the same (`fell`, `no contact`, `limits
    # exceeded`, a controller's unmet criteria), each with its numbers
    failures: list[str] = field(default_factory=list)
    extra: dict = field(default_factory=dict)  # further lines to print, label -> text
    data: dict = field(default_factory=dict)  # further measurements as numbers, for tests and scripts

    @property
    def realtime_factor(self) -> float:
        return self.seconds / self.wall_s if self.wall_s > 0 else float("inf")

    @property
    def stable(self) -> bool:
        return self.finite and not self.warnings

    @property
    def passed(self) -> bool:
        return self.stable and not self.failures

    def lines(self) -> list[str]:
        out = [
            f"engine           {self.engine} ({self.model})",
            f"simulated        {self.seconds:.3f} s "
            + (f"in {self.steps} steps of {self.timestep * 1e3:.3g} ms, " if self.steps > 0 else "(variable step), ")
            + f"{self.wall_s:.2f} s wall, realtime factor {self.realtime_factor:.3g}",
            f"finite           {'yes' if self.finite else 'NO (NaN or inf in the state)'}",
            f"warnings         {'; '.join(self.warnings) if self.warnings else 'none'}",
            f"limit excess     {self.max_limit_excess_deg:.2f} deg worst beyond range"
            + (f" ({self.worst_joint})" if self.worst_joint else ""),
            f"contacts         {self.contacts} at the end",
            f"kinetic energy   {self.kinetic_energy_J:.3g} J at the end",
            f"mean link speed  {self.mean_link_speed_m_s:.3g} m/s at the end",
        ]
        out += [f"{k.replace('_', ' '):<16s} {plain(v)}" for k, v in self.extra.items()]
        if not self.stable:
            out.append("verdict          UNSTABLE")
        elif self.failures:
            out.append(f"verdict          FAILED: {'; '.join(self.failures)}")
        else:
            out.append("verdict          STABLE")
        return out

    def as_dict(self) -> dict:
        return {**asdict(self), "realtime_factor": self.realtime_factor, "stable": self.stable, "passed": self.passed}


def plain(v) -> str:
    """A value for a person: floats to 3 significant digits, mappings as `k=v, ...`, lists joined."""
    if isinstance(v, bool) or v is None:
        return str(v)
    if isinstance(v, float):
        return f"{v:.3g}"
    if isinstance(v, dict):
        return ", ".join(f"{k}={plain(x)}" for k, x in v.items()) or "none"
    if isinstance(v, (list, tuple)):
        return ", ".join(plain(x) for x in v) or "none"
    return str(v)


class Excitation:
    """Muscle excitations over time. `spec` is one of
    - None or "off": every muscle at the model's default activation,
    - "random:HI:PERIOD" : every muscle uniform in [0, HI], resampled every PERIOD seconds (seeded),
    - "NAME=VALUE,NAME=VALUE" : named muscles held at VALUE, the others at `rest`."""

    def __init__(self, spec: str | None, muscles: list[str], rest: float = 0.0, seed: int = 0):
        self.muscles, self.rest, self.seed = list(muscles), float(rest), seed
        self.kind, self.hi, self.period, self.fixed = "off", 0.0, 0.0, {}
        if spec in (None, "", "off"):
            return
        self.check(spec)
        if spec.startswith("random:"):
            _, hi, period = spec.split(":")
            self.kind, self.hi, self.period = "random", float(hi), float(period)
            self._rng_cache: dict[int, np.ndarray] = {}
            return
        self.kind = "fixed"
        for part in spec.split(","):
            name, _, value = part.partition("=")
            if name not in self.muscles:
                raise MbuildError(f"--excite: unknown muscle {name!r}; the model has {len(self.muscles)} muscles "
                                  f"(e.g. {', '.join(self.muscles[:3])})")
            try:
                v = float(value)
            except ValueError:
                raise MbuildError(f"--excite {part!r}: expected NAME=VALUE with VALUE in [0, 1]") from None
            if not 0 <= v <= 1:
                raise MbuildError(f"--excite {part!r}: VALUE must lie in [0, 1]")
            self.fixed[name] = v

    @staticmethod
    def check(spec: str | None) -> None:
        """MbuildError unless `spec` is well formed (the muscle names are checked against the model later)."""
        if spec in (None, "", "off"):
            return
        if spec.startswith("random:") or spec == "random":
            parts = spec.split(":")
            try:
                hi, period = (float(x) for x in parts[1:]) if len(parts) == 3 else (None, None)
            except ValueError:
                hi = period = None
            if hi is None or not (0 <= hi <= 1) or not math.isfinite(period) or not 0 < period <= MAX_SECONDS:
                raise MbuildError(f"--excite {spec[:80]!r}: expected random:HI:PERIOD with numbers 0 <= HI <= 1 and "
                                  f"0 < PERIOD <= {MAX_SECONDS:g} s, e.g. random:0.3:0.05")
            return
        for part in spec.split(","):
            name, eq, value = part.partition("=")
            try:
                v = float(value)
            except ValueError:
                v = None
            if not eq or not name or v is None or not 0 <= v <= 1:
                raise MbuildError(f"--excite {part[:80]!r}: expected NAME=VALUE with VALUE a number in [0, 1] "
                                  "(or random:HI:PERIOD)")

    def at(self, t: float) -> np.ndarray:
        """Excitation of every muscle (in `muscles` order) at time t."""
        n = len(self.muscles)
        if self.kind == "off":
            return np.full(n, self.rest)
        if self.kind == "fixed":
            return np.array([self.fixed.get(m, self.rest) for m in self.muscles])
        k = int(t / self.period + 1e-9)
        if k not in self._rng_cache:
            self._rng_cache[k] = np.random.default_rng([self.seed, k]).uniform(0.0, self.hi, n)
        return self._rng_cache[k]


def model_file(folder: Path, suffix: str, kind: str) -> Path:
    """The built model of one format in `folder`: `<folder name><suffix>`, else the only such file
    (files starting with `_` are scratch copies, not models; an OpenSim setup file or y-up variant
    beside the model is no model of its own)."""
    folder = Path(folder)
    files = sorted(f for f in folder.glob(f"*{suffix}") if not f.name.startswith("_") and not is_companion(f))
    if not files:
        raise MbuildError(f"no {kind} ({suffix}) model in the folder (run `mbuild build` first)", file=folder)
    named = [f for f in files if f.stem == folder.name]
    return named[0] if named else files[0]


def check_trusted(folder: Path) -> dict:
    """The folder's stamp, if the folder is as an mbuild command wrote it and that run passed;
    else MbuildError saying what is wrong (a hand-edited model, a failed build, no stamp)."""
    doc = stamp_doc(folder)
    hint = "rebuild it, or pass --trust-edits to use the folder as it is"
    if doc is None or not isinstance(doc.get("files"), dict):
        raise MbuildError(f"no mbuild stamp (.mbuild-stamp): not a folder written by `mbuild build` or `mbuild "
                          f"convert`; {hint}", file=folder)
    if doc.get("passed") is not True:
        raise MbuildError(f"the stamp says this build failed validation (kept with --keep-failed); {hint}",
                          file=folder)
    changed = [rel for rel, entry in sorted(doc["files"].items()) if not matches(folder, {rel: entry})]
    if changed:
        more = f" (and {len(changed) - 1} more)" if len(changed) > 1 else ""
        raise MbuildError(f"{changed[0]}{more} changed since mbuild wrote it (or is missing); {hint}", file=folder)
    return doc


def run(folder: Path, engine: str, seconds: float, excite: str | None = None, log=print,
        trust_edits: bool = False, **options) -> Result:
    if engine not in ENGINES:
        raise MbuildError(f"unknown engine {engine!r}; expected one of {', '.join(ENGINES)}")
    folder = Path(folder)
    if not folder.is_dir():
        raise MbuildError("not a built model folder (run `mbuild build` first)", file=folder)
    if not (isinstance(seconds, (int, float)) and math.isfinite(seconds) and 0 < seconds <= MAX_SECONDS):
        raise MbuildError(f"--seconds {seconds!r}: expected a number in (0, {MAX_SECONDS:g}] s")
    Excitation.check(excite)
    if not trust_edits:
        check_trusted(folder)
    mod = importlib.import_module(f".{engine}", __name__)
    return mod.simulate(folder, seconds, excite, log=log, **options)
