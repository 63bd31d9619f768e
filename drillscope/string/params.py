"""Drill-string and bit-friction parameters.

One parameter set describes the string: the paper's appendix, in SI units, is the embedded
default. The TOML file format (used by every command that takes ``--string FILE``) has a
``[string]`` table keyed by the paper's symbols and a ``[friction]`` table for the constants
of eqs (11)-(15); any subset may be given, the rest default to the paper::

    [string]
    kp = 650.0      # N·m/rad
    wob = 2.5e5     # N

    [friction]
    nu = 0.6        # rad/s

Every other model (the reduced 2-DOF model, the estimator models) is derived from this set.
"""

from __future__ import annotations

import math
import os
from dataclasses import asdict, dataclass, field, fields, replace
from typing import Any, Mapping

from ..errors import ParameterError
from ..tomlio import read_toml, write_toml

__all__ = ["DrillString", "Friction", "load_string", "dump_string", "string_from_tables", "string_noise", "NOISE_KEYS"]


def _p(unit: str, doc: str, rule: str) -> Any:
    return field(metadata={"unit": unit, "doc": doc, "rule": rule})


@dataclass(frozen=True)
class Friction:
    """Constants of the hysteretic bit-friction law, eqs (10)-(15).

    Attributes are dimensionless unless a unit is given in brackets.
    """

    alpha1: float = _p("-", "Stribeck peak factor of f+ (eq 11)", ">=0")
    alpha2: float = _p("s²/rad²", "Stribeck decay factor of f+ (eq 11)", ">=0")
    f0: float = _p("-", "constant 0.97 of f- (eq 12)", ">=0")
    f2: float = _p("-", "reference level f2 of f- (eq 12)", ">0")
    f: float = _p("-", "base level f of f1 (eq 13)", ">=0")
    delta_f: float = _p("-", "low-speed rise Δf of f1 (eq 13)", ">=0")
    nu: float = _p("rad/s", "velocity scale v of eqs (13)-(14)", ">0")
    tau: float = _p("s", "time lag τ of eq (14)", ">=0")
    Dv: float = _p("rad/s", "zero-velocity band of eq (15)", ">0")


@dataclass(frozen=True)
class DrillString:
    """Lumped drill-string parameters of the high-fidelity model, eqs (2)-(16), in SI."""

    Jr: float = _p("kg·m²", "top-drive (rotary) inertia", ">0")
    Jp: float = _p("kg·m²", "drill-pipe inertia", ">0")
    Jc: float = _p("kg·m²", "drill-collar inertia", ">0")
    Jb: float = _p("kg·m²", "bit inertia", ">0")
    kp: float = _p("N·m/rad", "drill-pipe torsional stiffness", ">0")
    kc: float = _p("N·m/rad", "pipe-to-collar torsional stiffness", ">0")
    kb: float = _p("N·m/rad", "collar-to-bit torsional stiffness", ">0")
    cr: float = _p("N·m·s/rad", "top-drive viscous damping", ">=0")
    cp: float = _p("N·m·s/rad", "drill-pipe torsional damping", ">=0")
    cc: float = _p("N·m·s/rad", "pipe-to-collar torsional damping", ">=0")
    cb: float = _p("N·m·s/rad", "collar-to-bit torsional damping", ">=0")
    cm: float = _p("N·m·s/rad", "mud damping on the bit", ">=0")
    m: float = _p("kg", "collar mass with the mud", ">0")
    k: float = _p("N/m", "collar bending stiffness", ">=0")
    c: float = _p("N·s²/m²", "collar bending damping (force c·|v|·velocity)", ">=0")
    kw: float = _p("N/m", "borehole-wall contact stiffness", ">=0")
    cw: float = _p("N·s/m", "borehole-wall contact damping", ">=0")
    R: float = _p("m", "collar radius", ">0")
    Rh: float = _p("m", "borehole radius", ">R")
    e0: float = _p("m", "collar mass eccentricity", ">=0")
    wob: float = _p("N", "weight on bit", ">=0")
    mu_w: float = _p("-", "collar-wall friction coefficient", ">=0")
    friction: Friction = field(default_factory=lambda: PAPER_FRICTION)

    @property
    def clearance(self) -> float:
        """Radial clearance ``c0 = Rh - R`` between collar and wall [m]."""
        return self.Rh - self.R

    def updated(self, **changes: float) -> "DrillString":
        """Return a validated copy with some ``[string]`` parameters changed."""
        return string_from_tables(changes, {}, base=self)


#: The paper's appendix values (SI).
PAPER_FRICTION = Friction(
    alpha1=7.0, alpha2=6.0, f0=0.97, f2=0.25, f=0.32, delta_f=0.02, nu=0.6, tau=0.002,
    Dv=1e-3,
)
PAPER_STRING = DrillString(
    Jr=930.0, Jp=2122.0, Jc=549.0, Jb=370.0, kp=700.0, kc=1080.0, kb=907.0,
    cr=425.0, cp=140.0, cc=190.0, cb=181.0, cm=50.0, m=3941.0, k=1.4e5, c=387.0,
    kw=1e8, cw=437.0, R=0.1143, Rh=0.2143, e0=0.01, wob=3e5, mu_w=0.05,
    friction=PAPER_FRICTION,
)

_STRING_KEYS = [f.name for f in fields(DrillString) if f.name != "friction"]
_FRICTION_KEYS = [f.name for f in fields(Friction)]


def _number(where: str, key: str, value: Any, fix: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(f"{where}{key} = {value!r} is not a number; {fix}.")
    value = float(value)
    if not math.isfinite(value):
        raise ParameterError(f"{where}{key} = {value} is not finite; {fix}.")
    return value


def _check(where: str, obj: Any) -> None:
    for f in fields(obj):
        if f.name == "friction":
            continue
        rule, unit = f.metadata["rule"], f.metadata["unit"]
        value = getattr(obj, f.name)
        unit_txt = "" if unit == "-" else f" [{unit}]"
        if rule == ">0" and not value > 0:
            raise ParameterError(
                f"{where}{f.name} = {value:g} is impossible ({f.metadata['doc']} must be "
                f"positive); set {f.name} to a value > 0{unit_txt}."
            )
        if rule == ">=0" and not value >= 0:
            raise ParameterError(
                f"{where}{f.name} = {value:g} is impossible ({f.metadata['doc']} cannot be "
                f"negative); set {f.name} to a value >= 0{unit_txt}."
            )
        if rule == ">R" and not value > obj.R:
            raise ParameterError(
                f"{where}Rh = {value:g} m is not larger than the collar radius R = "
                f"{obj.R:g} m; the borehole must be wider than the collar, set Rh > R."
            )


def string_from_tables(
    string: Mapping[str, Any],
    friction: Mapping[str, Any],
    *,
    base: DrillString = PAPER_STRING,
    source: str = "",
) -> DrillString:
    """Build a validated :class:`DrillString` from ``[string]`` and ``[friction]`` tables.

    Parameters
    ----------
    string, friction : mapping
        Overrides keyed by the paper's symbols (SI units).
    base : DrillString
        The set that supplies every value not given.
    source : str
        Where the tables came from (a file name), for error messages.

    Raises
    ------
    ParameterError
        On an unknown key, a non-number or an impossible value.
    """
    prefix = f"{source}: " if source else ""
    out: dict[str, dict[str, float]] = {}
    for table, given, keys in (("string", string, _STRING_KEYS), ("friction", friction, _FRICTION_KEYS)):
        where = f"{prefix}[{table}] "
        if not isinstance(given, Mapping):
            raise ParameterError(f"{where}is not a table; write it as [{table}] with key = value lines.")
        for key, value in given.items():
            if key not in keys:
                raise ParameterError(
                    f"{where}has unknown key {key!r}; use one of {', '.join(keys)}."
                )
            out.setdefault(table, {})[key] = _number(
                where, key, value, f"give {key} as a number in SI units"
            )
    new_friction = replace(base.friction, **out.get("friction", {}))
    new = replace(base, **out.get("string", {}), friction=new_friction)
    _check(f"{prefix}[friction] ", new_friction)
    _check(f"{prefix}[string] ", new)
    return new


def load_string(path: str | os.PathLike[str] | None) -> DrillString:
    """Read a drill-string parameter file; ``None`` gives the paper's set.

    Parameters
    ----------
    path : path-like or None
        A TOML file with optional ``[string]`` and ``[friction]`` tables.

    Raises
    ------
    ParameterError
        With one sentence naming the file, the key and the fix.
    """
    if path is None:
        return PAPER_STRING
    return string_from_doc(read_toml(path, ParameterError), str(path))


#: The keys of a string file's optional ``[noise]`` table and their units: the sensor-noise
#: levels the string was identified with (``drillscope identify`` writes them).
NOISE_KEYS = {"speed": "rad/s", "torque": "N·m"}


def string_noise(doc: Mapping[str, Any], path: str) -> tuple[float, float] | None:
    """The ``[noise]`` table of a parsed string file: the surface speed's and torque's
    noise standard deviations [rad/s, N·m], or ``None`` without one.

    Raises
    ------
    ParameterError
        On an unknown key or a value that is not a finite number of at least 0.
    """
    table = doc.get("noise")
    if table is None:
        return None
    if not isinstance(table, dict) or set(table) - set(NOISE_KEYS):
        raise ParameterError(f"{path}: [noise] holds only {' and '.join(NOISE_KEYS)} (standard deviations in "
                             f"{' and '.join(NOISE_KEYS.values())}).")
    values = []
    for key, unit in NOISE_KEYS.items():
        value = table.get(key, 0.0)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
            raise ParameterError(f"{path}: noise.{key} = {value!r} is impossible; give a standard deviation in {unit}, "
                                 "0 or more.")
        values.append(float(value))
    return values[0], values[1]


def string_from_doc(doc: Mapping[str, Any], path: str) -> DrillString:
    """Build a :class:`DrillString` from a parsed lumped string file ``path``.

    Raises
    ------
    ParameterError
        On loose keys, unknown tables or bad values, and on a geometry file (which gives a
        string only at a bit depth: :func:`drillscope.string.geometry.load_string_or_geometry`).
    """
    if any(key in doc for key in ("rig", "mud", "bit", "section")):
        raise ParameterError(
            f"{path}: is a string geometry, which gives a string only at a bit depth; give the depth "
            f"(--depth M, or a log with bit depth) or read it with drillscope.string.geometry.load_string_or_geometry."
        )
    loose = [k for k, v in doc.items() if not isinstance(v, dict)]
    if loose:
        rig = ("top_drive_inertia", "top_drive_damping", "torque_sensor")  # a geometry's keys
        home = ("a geometry's [rig] (with its [mud], [bit] and [[section]] tables)" if loose[0] in rig
                else "[string] or [friction]")
        raise ParameterError(f"{path}: key {loose[0]!r} stands outside any table; put it under {home}.")
    extra = sorted(set(doc) - {"string", "friction", "noise"})
    if extra:
        raise ParameterError(
            f"{path}: unknown table [{extra[0]}]; a string file holds only [string], [friction] and [noise]."
        )
    string_noise(doc, path)  # checked with the string
    return string_from_tables(doc.get("string", {}), doc.get("friction", {}), source=str(path))


def string_tables(string: DrillString) -> dict[str, dict[str, float]]:
    """The ``[string]`` and ``[friction]`` tables of a parameter set."""
    values = asdict(string)
    return {"string": {k: values[k] for k in _STRING_KEYS}, "friction": values["friction"]}


def dump_string(string: DrillString, path: str | os.PathLike[str]) -> None:
    """Write every parameter of ``string`` to a TOML file (atomically)."""
    write_toml(path, string_tables(string))
