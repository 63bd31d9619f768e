"""Unit spellings converted without pint's registry (drillscope.io.units): the table of
known expressions agrees with pint, and only an unknown spelling imports pint."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

from drillscope.errors import FormatError
from drillscope.io import units

#: Every expression a known spelling normalises to, and every SI unit's own.
EXPRESSIONS = sorted({*units._SPELLINGS.values(), *units._RATE_SPELLINGS.values(), *units._SI.values()})


def test_every_known_spelling_has_its_factors_in_the_table():
    assert set(EXPRESSIONS) <= set(units._FACTORS)


@pytest.mark.parametrize("expression", EXPRESSIONS)
def test_the_table_agrees_with_pint(expression):
    pint = pytest.importorskip("pint")
    ureg = units._registry()
    for si, target in units._SI.items():
        try:
            want = float((1.0 * ureg.parse_expression(expression)).to(target).magnitude)
        except pint.errors.PintError:
            want = None
        got = units._FACTORS[expression].get(si)
        if want is None or got is None:
            assert got is want, (expression, si, got, want)  # the same dimensions convert, no other
        else:
            # the table holds pint 0.25's factors to the bit; a pint release that chains its
            # definitions in another order moves the last bits only (2 ulp = 4.4e-16 relative)
            assert got == pytest.approx(want, rel=4.5e-16, abs=0.0), (expression, si)


def test_known_spellings_do_not_import_pint_and_unknown_ones_do():
    code = textwrap.dedent("""
        import sys
        from drillscope.io.units import si_factor
        assert si_factor("kft.lbf", "N·m", "t") == 1355.8179483314002
        assert si_factor("RPM", "rad/s", "t") == si_factor("c/s", "rad/s", "t") / 60
        assert si_factor("spm", "1/s", "t") == 1 / 60
        for unit, si in (("psi", "Pa"), ("klbf", "N"), ("ft/h", "m/s"), ("ppg", "kg/m³"), ("gpm", "m³/s"),
                         ("in", "m"), ("deg", "rad"), ("lbm.ft2", "kg·m²"), ("tonne-force", "N"), ("ms", "s")):
            si_factor(unit, si, "t")
        print("pint" in sys.modules, "dask" in sys.modules)
        print(si_factor("furlong/fortnight", "m/s", "t"))
        print("pint" in sys.modules)
    """)
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    first, speed, later = done.stdout.split("\n")[:3]
    assert first == "False False"
    # a furlong a fortnight, by pint (its furlong is the US survey one, 2 ppm longer than 201.168 m)
    assert float(speed) == pytest.approx(201.168 / 1_209_600, rel=1e-5)
    assert later == "True"


def test_a_known_spelling_of_another_dimension_is_refused_without_pint():
    with pytest.raises(FormatError, match="is not a torque unit"):
        units.si_factor("psi", "N·m", "log.csv: column 3")
