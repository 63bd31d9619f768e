"""Issue 24, item 1: units are parsed by a grammar, never evaluated, and their factors
bounded (drillscope.io.units.parse_unit, FACTOR_BOUNDS)."""

from __future__ import annotations

import pytest

from drillscope.errors import FormatError
from drillscope.io import units


@pytest.mark.parametrize("unit, reason", [
    ("9**9**9**9*m", "a power applies only to a unit name"),   # hung pint's parse_expression for ever
    ("10**400*m", "a power applies only to a unit name"),      # OverflowError, exit 1
    ("m/0", "the number 0 is not a scale"),                    # ZeroDivisionError, exit 1
    ("ft/0", "the number 0 is not a scale"),
    ("0*ft", "the number 0 is not a scale"),                   # every value read as 0 m
    ("1e400 ft", "is not a scale"),
    ("m/s/s", "divides twice"),
    ("m^99", "the power 99"),
    ("m^0", "the power 0"),
    ("x" * 65, "longer than 64 characters"),
    ("m//s", "is not a unit name"),
    ("m٣", "is not a unit name"),                              # a non-ASCII digit is not a power
    ("²", "is not a unit name"),
    ("__import__('os')", "is not a unit name"),
    ("m/", "ends in a separator or a division"),
])
def test_spellings_outside_the_grammar_are_one_sentence(unit, reason):
    with pytest.raises(FormatError, match=reason) as info:
        units.si_factor(unit, "m", "log.xml: curve BPOS")
    message = str(info.value)
    assert message.startswith("log.xml: curve BPOS: unit ") and message.endswith(".") and "\n" not in message


@pytest.mark.parametrize("unit", ["nan*ft", "inf*ft", "pi*m", "e*m", "degC", "ppm*m", "furlong_per_sec"])
def test_names_that_are_not_units_are_unknown(unit):
    with pytest.raises(FormatError, match="is unknown or is not a length unit"):
        units.si_factor(unit, "m", "log.xml: curve BPOS")


@pytest.mark.parametrize("unit, si", [("Gm", "m"), ("Mm", "m"), ("speed_of_light", "m/s"), ("µN*m", "N·m"),
                                      ("Tlbf", "N"), ("1e9 ft", "m")])
def test_real_units_of_implausible_size_are_refused(unit, si):
    with pytest.raises(FormatError, match="outside the .* can be"):
        units.si_factor(unit, si, "log.xml: curve X")


@pytest.mark.parametrize("unit, si, factor", [
    ("1000 ft", "m", 304.8), ("1000ft", "m", 304.8), ("km", "m", 1000.0), ("m^3/min", "m³/s", 1 / 60),
    ("m**3/min", "m³/s", 1 / 60), ("m³/min", "m³/s", 1 / 60), ("kg m-3", "kg/m³", 1.0), ("s-1", "1/s", 1.0),
    ("/h", "1/s", 1 / 3600), ("kgf/cm2", "Pa", 98066.5), ("kN·m", "N·m", 1000.0), ("kN * m", "N·m", 1000.0),
    ("ft/100", "m", 0.003048), ("2.5 mm", "m", 0.0025), ("lbf·ft", "N·m", 1.3558179483314001),
    ("furlong/fortnight", "m/s", 201.168 / 1_209_600), ("MPa", "Pa", 1e6), ("kPa", "Pa", 1e3),
])
def test_grammar_reads_the_usual_spellings(unit, si, factor):
    assert units.si_factor(unit, si, "t") == pytest.approx(factor, rel=1e-5)


def test_parse_unit_gives_the_names_and_powers_without_pint():
    assert units.parse_unit("1000 ft·lbf") == (1000.0, [("ft", 1), ("lbf", 1)])
    assert units.parse_unit("lbm.ft²") == (1.0, [("lbm", 1), ("ft", 2)])
    assert units.parse_unit("kg/m^3") == (1.0, [("kg", 1), ("m", -3)])
    assert units.parse_unit("m3/s") == (1.0, [("m", 3), ("s", -1)])
    assert units.parse_unit("/min") == (1.0, [("min", -1)])
    with pytest.raises(units.UnitSyntaxError):
        units.parse_unit("1/0")


def test_every_table_factor_is_within_the_bounds():
    for expression, factors in units._FACTORS.items():
        for si, factor in factors.items():
            low, high = units.FACTOR_BOUNDS[si]
            assert low <= factor <= high, (expression, si, factor)
