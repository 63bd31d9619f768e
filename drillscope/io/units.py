"""Units at the boundary: vendor unit spellings to SI factors, through pint.

Readers convert every channel once, here, to the SI unit of its role (drillscope.io.log.ROLES);
inside drillscope everything is SI. Vendor spellings (``kN·m``, ``kft.lbf``, ``c/s``,
``tonne-force`` ...) are first normalised through a short table, then pint checks the
dimension and gives the factor. pint's registry costs about 0.3 s to build, once per
process, only when a reader meets a unit that is not already SI.
"""

from __future__ import annotations

import re
from functools import lru_cache

from ..errors import FormatError

__all__ = ["si_factor", "QUANTITY_OF_UNIT"]

#: SI unit of each canonical role unit, with its pint expression.
_SI = {"rad/s": "radian/second", "N·m": "newton*meter", "rad": "radian", "m": "meter", "N": "newton", "s": "second",
       "m³/s": "meter**3/second", "1/s": "1/second", "Pa": "pascal", "m/s": "meter/second",
       "kg/m³": "kilogram/meter**3", "kg·m²": "kilogram*meter**2", "kg": "kilogram"}

#: Normalised vendor spelling -> pint expression.
_SPELLINGS = {
    "rad/s": "radian/second", "rpm": "revolution/minute", "rev/min": "revolution/minute",
    "r/min": "revolution/minute", "1/min": "revolution/minute", "c/s": "revolution/second",
    "rev/s": "revolution/second", "rps": "revolution/second", "deg/s": "degree/second",
    "n.m": "newton*meter", "nm": "newton*meter", "kn.m": "kilonewton*meter", "knm": "kilonewton*meter",
    "dan.m": "decanewton*meter", "ft.lbf": "foot*force_pound", "ft.lb": "foot*force_pound",
    "lbf.ft": "foot*force_pound", "ftlbf": "foot*force_pound", "kft.lbf": "1000*foot*force_pound",
    "kft.lb": "1000*foot*force_pound", "klbf.ft": "1000*foot*force_pound", "kftlbf": "1000*foot*force_pound",
    "kgf.m": "kilogram_force*meter", "m.kgf": "kilogram_force*meter",
    "m": "meter", "ft": "foot", "in": "inch",
    "n": "newton", "kn": "kilonewton", "dan": "decanewton", "lbf": "force_pound", "klbf": "1000*force_pound",
    "kip": "1000*force_pound", "kgf": "kilogram_force", "tf": "metric_ton_force", "tonne.force": "metric_ton_force",
    "tonf": "metric_ton_force", "t": "metric_ton_force",
    "rad": "radian", "deg": "degree", "rev": "revolution",
    "s": "second", "sec": "second", "ms": "millisecond", "min": "minute", "h": "hour",
    "m3/s": "meter**3/second", "m^3/s": "meter**3/second", "m3/min": "meter**3/minute", "m3/h": "meter**3/hour",
    "l/s": "liter/second", "l/min": "liter/minute", "lpm": "liter/minute", "gpm": "gallon/minute",
    "galus/min": "gallon/minute", "usgal/min": "gallon/minute", "bbl/min": "oil_barrel/minute",
    "pa": "pascal", "kpa": "kilopascal", "mpa": "megapascal", "bar": "bar", "psi": "psi", "kpsi": "kilopsi",
    "m/h": "meter/hour", "m/hr": "meter/hour", "ft/h": "foot/hour", "ft/hr": "foot/hour", "m/min": "meter/minute",
    "ft/min": "foot/minute",
    "kg/m3": "kilogram/meter**3", "kg/m^3": "kilogram/meter**3", "ppg": "pound/gallon", "lbm/gal": "pound/gallon",
    "lb/gal": "pound/gallon", "g/cm3": "gram/centimeter**3", "sg": "gram/centimeter**3",
    "kg.m2": "kilogram*meter**2", "kg.m^2": "kilogram*meter**2", "kg.m²": "kilogram*meter**2",
    "lbm.ft2": "pound*foot**2", "lbm.ft²": "pound*foot**2", "lbm.ft^2": "pound*foot**2", "lb.ft2": "pound*foot**2", "lb.ft^2": "pound*foot**2",
    "kg": "kilogram", "lbm": "pound", "inch": "inch", "gpa": "gigapascal",
}

#: Spellings whose meaning depends on the quantity: a per-minute count is revolutions for a
#: speed and strokes for a stroke rate.
_RATE_SPELLINGS = {"1/min": "1/minute", "spm": "1/minute", "stk/min": "1/minute", "strokes/min": "1/minute",
                   "/min": "1/minute", "1/s": "1/second", "hz": "1/second", "c/s": "1/second", "spm/min": "1/minute"}
#: Spellings of a plain number (codes, shares): SI unit ``-``.
_PLAIN = ("", "-", "none", "unitless", "dimensionless", "code", "n/a", "1")

#: SI unit implied by each normalised spelling's dimension (for messages and tests).
QUANTITY_OF_UNIT = {"rad/s": "speed", "N·m": "torque", "rad": "angle", "m": "length", "N": "force", "s": "time",
                    "m³/s": "flow rate", "1/s": "rate", "Pa": "pressure", "m/s": "velocity", "%": "share",
                    "kg/m³": "density", "kg·m²": "inertia", "kg": "mass",
                    "-": "plain-number"}


def _normalise(unit: str) -> str:
    text = unit.strip().lower().replace("·", ".").replace("*", ".").replace("×", ".").replace("-", ".")
    text = re.sub(r"\s+", ".", text)
    return re.sub(r"\.+", ".", text).strip(".")


@lru_cache(maxsize=1)
def _registry():  # type: ignore[no-untyped-def]
    import pint

    return pint.UnitRegistry()


@lru_cache(maxsize=256)
def _factor(expression: str, si: str) -> float | None:
    import pint

    ureg = _registry()
    try:
        return float((1.0 * ureg.parse_expression(expression)).to(_SI[si]).magnitude)
    except (pint.errors.PintError, AttributeError, TypeError, ValueError, SyntaxError, AssertionError):
        return None


def si_factor(unit: str, si: str, where: str) -> float:
    """Factor that converts values in ``unit`` to the SI unit ``si`` (multiply).

    Parameters
    ----------
    unit : str
        The unit as the file spells it (``"kft.lbf"``, ``"RPM"``, ``"kN·m"`` ...).
    si : str
        The role's SI unit (:data:`QUANTITY_OF_UNIT`): ``rad/s``, ``N·m``, ``rad``, ``m``, ``N``,
        ``s``, ``m³/s``, ``1/s``, ``Pa``, ``m/s``, ``kg/m³``, ``kg·m²``, ``kg``, or ``%`` and ``-`` (shares and codes, never
        converted).
    where : str
        File and column, for the error message.

    Raises
    ------
    FormatError
        When the unit is unknown or of another dimension.
    """
    key = _normalise(unit)
    if key == _normalise(si):
        return 1.0
    if si in ("-", "%"):  # codes and shares are not converted
        if (si == "-" and key in _PLAIN) or (si == "%" and key in ("%", "percent", "pct")):
            return 1.0
        raise FormatError(f"{where}: unit {unit!r} is not a {QUANTITY_OF_UNIT[si]} unit; give the column's unit "
                          f"explicitly in a channel map (e.g. unit = \"{si}\").")
    factor = None
    if si == "1/s" and key in _RATE_SPELLINGS:
        factor = _factor(_RATE_SPELLINGS[key], si)
    elif key in _SPELLINGS:
        factor = _factor(_SPELLINGS[key], si)
    elif re.fullmatch(r"[a-z_0-9*/. ]+", unit.strip().lower()):
        factor = _factor(unit.strip(), si)
    if factor is None:
        raise FormatError(
            f"{where}: unit {unit!r} is unknown or is not a {QUANTITY_OF_UNIT[si]} unit; "
            f"give the column's unit explicitly in a channel map (e.g. unit = \"{si}\")."
        )
    return factor
