"""Units at the boundary: vendor unit spellings to SI factors, through pint.

Readers convert every channel once, here, to the SI unit of its role (drillscope.io.log.ROLES);
inside drillscope everything is SI. Vendor spellings (``kN·m``, ``kft.lbf``, ``c/s``,
``tonne-force`` ...) are first normalised through a short table to a pint expression, whose
factor to each SI unit of its dimension :data:`_FACTORS` holds. pint itself is imported only
for a spelling those tables do not know: its registry costs 0.3-0.5 s to build, once per
process, and importing pint imports dask. ``tests/test_units.py`` checks every entry of
:data:`_FACTORS` against pint, and that no other SI unit converts.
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


#: pint expression (each value of :data:`_SPELLINGS`, :data:`_RATE_SPELLINGS` and :data:`_SI`) ->
#: its factor to every SI unit of :data:`_SI` it converts to, as pint 0.25 computes it (kept to
#: the bit so that results stay as they were; pint counts the radian dimensionless, so a
#: revolution rate converts to rad/s and to 1/s alike).
_FACTORS: dict[str, dict[str, float]] = {
    "1/minute": {"rad/s": 0.016666666666666666, "1/s": 0.016666666666666666},
    "1/second": {"rad/s": 1.0, "1/s": 1.0},
    "1000*foot*force_pound": {"N·m": 1355.8179483314002},
    "1000*force_pound": {"N": 4448.221615260501},
    "bar": {"Pa": 100000.0},
    "decanewton": {"N": 10.0},
    "decanewton*meter": {"N·m": 10.0},
    "degree": {"rad": 0.017453292519943295},
    "degree/second": {"rad/s": 0.017453292519943295, "1/s": 0.017453292519943295},
    "foot": {"m": 0.30479999999999996},
    "foot*force_pound": {"N·m": 1.3558179483314001},
    "foot/hour": {"m/s": 8.466666666666666e-05},
    "foot/minute": {"m/s": 0.0050799999999999994},
    "force_pound": {"N": 4.4482216152605005},
    "gallon/minute": {"m³/s": 6.309019639999999e-05},
    "gigapascal": {"Pa": 1000000000.0},
    "gram/centimeter**3": {"kg/m³": 999.9999999999999},
    "hour": {"s": 3600.0},
    "inch": {"m": 0.0254},
    "kilogram": {"kg": 1.0},
    "kilogram*meter**2": {"kg·m²": 1.0},
    "kilogram/meter**3": {"kg/m³": 1.0},
    "kilogram_force": {"N": 9.80665},
    "kilogram_force*meter": {"N·m": 9.80665},
    "kilonewton": {"N": 1000.0},
    "kilonewton*meter": {"N·m": 1000.0},
    "kilopascal": {"Pa": 1000.0},
    "kilopsi": {"Pa": 6894757.293168363},
    "liter/minute": {"m³/s": 1.666666666666667e-05},
    "liter/second": {"m³/s": 0.0010000000000000002},
    "megapascal": {"Pa": 1000000.0},
    "meter": {"m": 1.0},
    "meter**3/hour": {"m³/s": 0.0002777777777777778},
    "meter**3/minute": {"m³/s": 0.016666666666666666},
    "meter**3/second": {"m³/s": 1.0},
    "meter/hour": {"m/s": 0.0002777777777777778},
    "meter/minute": {"m/s": 0.016666666666666666},
    "meter/second": {"m/s": 1.0},
    "metric_ton_force": {"N": 9806.65},
    "millisecond": {"s": 0.001},
    "minute": {"s": 60.0},
    "newton": {"N": 1.0},
    "newton*meter": {"N·m": 1.0},
    "oil_barrel/minute": {"m³/s": 0.0026497882487999994},
    "pascal": {"Pa": 1.0},
    "pound": {"kg": 0.4535923700000001},
    "pound*foot**2": {"kg·m²": 0.0421401100938048},
    "pound/gallon": {"kg/m³": 119.82642731689667},
    "psi": {"Pa": 6894.7572931683635},
    "radian": {"rad": 1.0},
    "radian/second": {"rad/s": 1.0, "1/s": 1.0},
    "revolution": {"rad": 6.283185307179586},
    "revolution/minute": {"rad/s": 0.10471975511965977, "1/s": 0.10471975511965977},
    "revolution/second": {"rad/s": 6.283185307179586, "1/s": 6.283185307179586},
    "second": {"s": 1.0},
}


@lru_cache(maxsize=1)
def _registry():  # type: ignore[no-untyped-def]
    import pint

    return pint.UnitRegistry()


@lru_cache(maxsize=256)
def _factor(expression: str, si: str) -> float | None:
    """The factor from the pint ``expression`` to the SI unit ``si``, None for another
    dimension or no unit: from :data:`_FACTORS` where it is listed, else by pint."""
    if expression in _FACTORS:
        return _FACTORS[expression].get(si)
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
