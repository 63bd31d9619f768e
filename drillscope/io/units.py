"""Units at the boundary: vendor unit spellings to SI factors, through pint.

Readers convert every channel once, here, to the SI unit of its role (drillscope.io.log.ROLES);
inside drillscope everything is SI. Vendor spellings (``kN·m``, ``kft.lbf``, ``c/s``,
``tonne-force`` ...) are first normalised through a short table to a pint expression, whose
factor to each SI unit of its dimension :data:`_FACTORS` holds. A spelling those tables do not
know is parsed by a grammar (:func:`parse_unit`: unit names, prefixes, ``·``/``*``/``/``, small
integer powers, bounded positive scale numbers), never evaluated as an expression; pint is
imported only then, to look up each parsed name: its registry costs 0.3-0.5 s to build, once
per process, and importing pint imports dask. Every factor must lie within its SI unit's
:data:`FACTOR_BOUNDS` (docs/reliability.md). ``tests/test_units.py`` checks every entry of
:data:`_FACTORS` against pint, and that no other SI unit converts.
"""

from __future__ import annotations

import re
from functools import lru_cache

import numpy as np

from ..errors import FormatError

__all__ = ["si_factor", "parse_unit", "UnitSyntaxError", "QUANTITY_OF_UNIT", "FACTOR_BOUNDS", "MAX_UNIT_LENGTH",
           "MAX_POWER", "MAX_SCALE"]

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
    "lbm.ft2": "pound*foot**2", "lbm.ft²": "pound*foot**2", "lbm.ft^2": "pound*foot**2", "lb.ft2": "pound*foot**2",
    "lb.ft^2": "pound*foot**2",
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


#: Plausible factors of a unit to each SI unit [SI unit per unit], (lowest, highest): a unit
#: outside them (``Gm`` for a depth, ``µN·m`` for a torque) is refused as a mistake, never
#: converted (docs/reliability.md, "Units").
FACTOR_BOUNDS: dict[str, tuple[float, float]] = {
    "rad/s": (1e-5, 1e3), "N·m": (1e-3, 1e7), "rad": (1e-5, 1e3), "m": (1e-6, 1e4), "N": (1e-3, 1e7),
    "s": (1e-9, 1e5), "m³/s": (1e-9, 1e2), "1/s": (1e-5, 1e3), "Pa": (1e-3, 1e10), "m/s": (1e-7, 1e3),
    "kg/m³": (1e-3, 1e5), "kg·m²": (1e-6, 1e4), "kg": (1e-6, 1e7),
}
#: Longest unit spelling read [characters].
MAX_UNIT_LENGTH = 64
#: Largest magnitude of an integer power in a unit (``m^3``, ``s⁻²``).
MAX_POWER = 4
#: Scale numbers in a unit (``1000 ft``, ``kft`` is a prefix) lie in [1/MAX_SCALE, MAX_SCALE].
MAX_SCALE = 1e9
#: Names pint counts dimensionless that are units here (angles, shares); any other
#: dimensionless name (``pi``, ``ppm`` ...) is not a unit of a quantity drillscope reads.
_DIMENSIONLESS_UNITS = ("radian", "degree", "revolution", "turn", "cycle", "percent", "arcminute", "arcsecond",
                        "gradian")

_NUMBER = re.compile(r"[0-9]+(?:\.[0-9]+)?(?:[eE][+-]?[0-9]{1,3})?")
_LETTER = r"[^\W\d_⁰¹²³⁴⁵⁶⁷⁸⁹]"  # a letter: a word character that is no digit (superscripts are powers)
_NAME = re.compile(rf"°{_LETTER}*|%|{_LETTER}(?:{_LETTER}|_(?={_LETTER}))*")
_POWER = re.compile(r"\s*(?:\^|\*\*)\s*([+-]?[0-9]{1,3})|([⁺⁻]?[⁰¹²³⁴⁵⁶⁷⁸⁹]{1,3})|(-?[0-9])(?![0-9.])")
_SEP = re.compile(r"\s*[·*.×⋅-]\s*|\s+")
_DIV = re.compile(r"\s*/\s*")
_SUPERSCRIPT = str.maketrans("⁺⁻⁰¹²³⁴⁵⁶⁷⁸⁹", "+-0123456789")


class UnitSyntaxError(ValueError):
    """A unit spelling outside the grammar of :func:`parse_unit` (the reason in words)."""


def parse_unit(unit: str) -> tuple[float, list[tuple[str, int]]]:
    """A unit spelling as a scale and a product of named units with integer powers.

    The grammar (nothing is evaluated)::

        unit   := side [ "/" side ]
        side   := term { [sep] term }          sep: "·" "*" "." "×" "-" or space
        term   := number | name [ power ]
        power  := "^" int | "**" int | superscript digits | one digit (or "-" and one
                  digit) right after the name: m3, s-1
        number := digits [ "." digits ] [ "e" [sign] digits ]

    Parameters
    ----------
    unit : str
        The spelling (``"kN·m"``, ``"1000 ft*lbf"``, ``"m^3/min"``, ``"lbm.ft²"``).

    Returns
    -------
    scale : float
        The product of the numbers [-], each positive, finite and within
        [1/:data:`MAX_SCALE`, :data:`MAX_SCALE`].
    names : list of (str, int)
        Each unit name with its power (negative in the denominator), at most
        :data:`MAX_POWER` in magnitude.

    Raises
    ------
    UnitSyntaxError
        For any spelling outside the grammar, in words.
    """
    text = unit.strip()
    if len(text) > MAX_UNIT_LENGTH:
        raise UnitSyntaxError(f"it is longer than {MAX_UNIT_LENGTH} characters")
    scale, names, sign, pos, expect_term = 1.0, [], 1, 0, True
    while pos < len(text):
        if not expect_term:
            m = _DIV.match(text, pos)
            if m:
                if sign < 0:
                    raise UnitSyntaxError("it divides twice: write a/b/c as a/b·c")
                sign, pos, expect_term = -1, m.end(), True
                continue
            m = _SEP.match(text, pos)
            if m and m.end() < len(text) and not text.startswith("/", m.end()):
                pos, expect_term = m.end(), True
                continue
            if not (_NUMBER.match(text, pos) or _NAME.match(text, pos)):
                raise UnitSyntaxError(f"{text[pos]!r} at character {pos + 1} is not a unit name, a number, "
                                      "a separator or a power")
        if pos == 0 and text.startswith("/"):  # "/min": a rate
            sign, pos = -1, _DIV.match(text, 0).end()  # type: ignore[union-attr]
            continue
        m = _NUMBER.match(text, pos)
        if m:
            value = float(m.group())
            if not (1.0 / MAX_SCALE <= value <= MAX_SCALE):
                raise UnitSyntaxError(f"the number {m.group()} is not a scale between {1 / MAX_SCALE:g} and "
                                      f"{MAX_SCALE:g}")
            pos = m.end()
            if re.match(r"\s*(?:\^|\*\*)", text[pos:]) or (pos < len(text) and text[pos] in "⁺⁻⁰¹²³⁴⁵⁶⁷⁸⁹"):
                raise UnitSyntaxError("a power applies only to a unit name, never to a number")
            scale = scale * value if sign > 0 else scale / value
            expect_term = False
            continue
        m = _NAME.match(text, pos)
        if not m:
            raise UnitSyntaxError(f"{text[pos]!r} at character {pos + 1} is not a unit name, a number, a "
                                  "separator or a power")
        name, pos, power = m.group(), m.end(), 1
        p = _POWER.match(text, pos)
        if p:
            digits = p.group(1) or (p.group(2) or "").translate(_SUPERSCRIPT) or p.group(3)
            try:
                power = int(digits)
            except ValueError:
                raise UnitSyntaxError(f"the power of {name!r} is not an integer") from None
            if not 0 < abs(power) <= MAX_POWER:
                raise UnitSyntaxError(f"the power {power} of {name!r} is not a whole number from 1 to {MAX_POWER} "
                                      "(or its negative)")
            pos = p.end()
        names.append((name, sign * power))
        expect_term = False
    if expect_term and (names or scale != 1.0 or sign < 0):
        raise UnitSyntaxError("it ends in a separator or a division")
    if not names:
        raise UnitSyntaxError("it names no unit")
    return scale, names


@lru_cache(maxsize=1)
def _registry():  # type: ignore[no-untyped-def]
    import pint

    return pint.UnitRegistry()


@lru_cache(maxsize=256)
def _factor(expression: str, si: str) -> float | None:
    """The factor from the listed expression ``expression`` to the SI unit ``si``, None for
    another dimension: from :data:`_FACTORS` (every value of the spelling tables is there),
    else by pint for a listed expression a newer table lacks."""
    if expression in _FACTORS:
        return _FACTORS[expression].get(si)
    return _grammar_factor(expression, si)


@lru_cache(maxsize=256)
def _grammar_factor(unit: str, si: str) -> float | None:
    """The factor from ``unit`` (parsed by :func:`parse_unit`, each name looked up in pint's
    registry, nothing evaluated) to ``si``, None for another dimension or an unknown name.

    Raises
    ------
    UnitSyntaxError
        For a spelling outside the grammar.
    """
    import pint

    scale, names = parse_unit(unit)
    ureg = _registry()
    quantity = ureg.Quantity(1.0)
    try:
        for name, power in names:
            canonical = _unit_name(ureg, name)
            if canonical is None:
                return None
            quantity = quantity * ureg.Quantity(1.0, canonical) ** power
        factor = float(quantity.to(_SI[si]).magnitude) * scale
    except (pint.errors.PintError, ArithmeticError, TypeError, ValueError, KeyError):
        return None
    return factor if np.isfinite(factor) and factor > 0 else None


def _unit_name(ureg, name: str) -> str | None:  # type: ignore[no-untyped-def]
    """pint's name of a unit spelled ``name`` (as written, else in lower case), None where it
    is not a unit (unknown, or a dimensionless constant such as ``pi``)."""
    import pint

    for spelling in dict.fromkeys((name, name.lower())):
        try:
            canonical = ureg.get_name(spelling)
        except (pint.errors.PintError, AttributeError, ValueError):
            continue
        if not re.fullmatch(r"[A-Za-z_]+", canonical):
            continue
        if ureg.Quantity(1.0, canonical).dimensionless and canonical not in _DIMENSIONLESS_UNITS:
            return None
        return canonical
    return None


def si_factor(unit: str, si: str, where: str) -> float:
    """Factor that converts values in ``unit`` to the SI unit ``si`` (multiply).

    A spelling of the tables is converted without pint; any other is parsed by
    :func:`parse_unit` (never evaluated) and its names looked up in pint's registry. The
    factor must lie within the role's :data:`FACTOR_BOUNDS`.

    Parameters
    ----------
    unit : str
        The unit as the file spells it (``"kft.lbf"``, ``"RPM"``, ``"kN·m"`` ...).
    si : str
        The role's SI unit (:data:`QUANTITY_OF_UNIT`): ``rad/s``, ``N·m``, ``rad``, ``m``, ``N``,
        ``s``, ``m³/s``, ``1/s``, ``Pa``, ``m/s``, ``kg/m³``, ``kg·m²``, ``kg``, or ``%`` and ``-``
        (shares and codes, never converted).
    where : str
        File and column, for the error message.

    Returns
    -------
    float
        The factor [SI unit per ``unit``].

    Raises
    ------
    FormatError
        When the unit is outside the grammar, unknown, of another dimension or of an
        implausible size.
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
    else:
        try:
            factor = _grammar_factor(unit.strip(), si)
        except UnitSyntaxError as exc:
            raise FormatError(f"{where}: unit {_shown(unit)} is not read ({exc}); write it as unit names with "
                              "prefixes, ·, * or /, small integer powers and positive scale numbers (e.g. "
                              f"unit = \"{si}\").") from None
    if factor is None:
        raise FormatError(
            f"{where}: unit {_shown(unit)} is unknown or is not a {QUANTITY_OF_UNIT[si]} unit; "
            f"give the column's unit explicitly in a channel map (e.g. unit = \"{si}\")."
        )
    low, high = FACTOR_BOUNDS[si]
    if not low <= factor <= high:
        raise FormatError(f"{where}: unit {_shown(unit)} is {factor:.3g} {si}, outside the {low:g} to {high:g} {si} "
                          f"a {QUANTITY_OF_UNIT[si]} unit of a drilling log can be; give the column's real unit "
                          f"explicitly in a channel map (e.g. unit = \"{si}\").")
    return factor


def _shown(unit: str) -> str:
    """A unit for a message: its first :data:`MAX_UNIT_LENGTH` characters, quoted."""
    return repr(unit if len(unit) <= MAX_UNIT_LENGTH else unit[:MAX_UNIT_LENGTH] + "…")
