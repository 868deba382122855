"""The thesis's parameter tables (5.1, 5.2, 6.2) and the unit conversion of chapter 4.

Every row of the tables prints a value in SI units and the same value in the code's units,
millimetre, microgram, microsecond (§4.1: SP_m = 1e9, SP_x = 1e3, SP_t = 1e6, so a quantity
of dimension M^a L^b T^c scales by 10^(9a + 3b + 6c)). ``graindem.THESIS.to_engine`` must map the
first column onto the second. The values, as printed, are in ``tests/data/thesis_tables.json``.

Tolerance of a row: a value printed with one significant digit (1e8, 0.2, 2000) is an exact
input of the thesis; one printed with more digits (2.4167e10, 221.35, 66.667) is rounded, or
truncated, in its last digit, so the two columns may differ by one unit in the last printed
digit of either (221.35 ↔ 7000 is the largest case: 7000/10^1.5 = 221.359, printed truncated).
The E* rows are also checked against eq. 3.7 from G and ν, single species E* = 2G/(3(1 − ν)).
"""

from __future__ import annotations

import json
import math
from decimal import Decimal
from pathlib import Path

import pytest

import graindem
from graindem import (
    BACKGROUND_DAMPING,
    GLASS,
    LINEAR_GLASS,
    RUBBER_1,
    RUBBER_2,
    RUBBER_3,
    THESIS,
    THESIS_TIME_STEP,
    Material,
    Simulation,
    effective_modulus,
)
from graindem import units as U

DATA = json.loads((Path(__file__).parent / "data" / "thesis_tables.json").read_text())
ROWS = [(table, row) for table, t in DATA["tables"].items() for row in t["rows"]]
ROUND_OFF = 1e-12


def printed_precision(text: str) -> float:
    """Relative size of one unit in the last printed digit; 0 for a one-digit (exact) value."""
    d = Decimal(text).normalize()
    sign, digits, exponent = d.as_tuple()
    if len(digits) == 1:
        return 0.0
    return float(Decimal(1).scaleb(exponent) / abs(d))


def tolerance(*printed: str) -> float:
    return max(printed_precision(p) for p in printed) + ROUND_OFF


def test_printed_precision_reads_the_last_digit():
    assert printed_precision("221.35") == pytest.approx(0.01 / 221.35)
    assert printed_precision("2.4167e10") == pytest.approx(1e6 / 2.4167e10)
    assert printed_precision("1e8") == 0.0
    assert printed_precision("2000") == 0.0


@pytest.mark.parametrize("table, row", ROWS, ids=[f"{t}:{r['symbol']}" for t, r in ROWS])
def test_thesis_units_reproduce_the_code_column(table, row):
    si, code = row["si"], row["code"]
    converted = THESIS.to_engine(float(si), tuple(row["dimension"]))
    assert converted == pytest.approx(float(code), rel=tolerance(si, code)), (table, row)


_NAMED = {
    "<r>": U.LENGTH, "rho": U.DENSITY, "k": U.STIFFNESS, "k_t": U.STIFFNESS,
    "gamma": U.DAMPING, "gamma_t": U.DAMPING, "gamma_b": U.DAMPING, "dt": U.TIME,
    "E*": U.PRESSURE, "eta_H": U.THESIS_HERTZ_VISCOSITY,
}


DIMENSIONED = [(t, r) for t, r in ROWS if r["dimension"] != [0, 0, 0]]


@pytest.mark.parametrize("table, row", DIMENSIONED,
                         ids=[f"{t}:{r['symbol']}" for t, r in DIMENSIONED])
def test_each_unit_is_the_package_dimension(table, row):
    base = row["symbol"].rstrip("0123456789").removesuffix("_")
    assert tuple(row["dimension"]) == _NAMED[base], row


def _row(table: str, symbol: str) -> dict:
    return next(r for r in DATA["tables"][table]["rows"] if r["symbol"] == symbol)


@pytest.mark.parametrize("entry", DATA["elastic_constants"]["materials"],
                         ids=lambda e: e["material"])
def test_effective_modulus_of_eq_3_7_matches_the_tables(entry):
    m = Material(entry["material"], density=1.0, shear_modulus=entry["shear_modulus"],
                 poisson=entry["poisson"])
    row = _row(entry["table"], entry["effective_modulus_symbol"])
    e_star = effective_modulus(m, m)
    assert e_star == pytest.approx(2 * m.shear_modulus / (3 * (1 - m.poisson)), rel=ROUND_OFF)
    assert e_star == pytest.approx(float(row["si"]), rel=tolerance(row["si"]))
    assert THESIS.to_engine(e_star, U.PRESSURE) == pytest.approx(float(row["code"]),
                                                                 rel=tolerance(row["code"]))


def _si(table: str, symbol: str) -> float:
    return float(_row(table, symbol)["si"])


def test_presets_hold_the_tables_values():
    assert LINEAR_GLASS.density == _si("5.1", "rho")
    assert LINEAR_GLASS.stiffness == _si("5.1", "k")
    assert LINEAR_GLASS.tangential_stiffness == _si("5.1", "k_t")
    assert LINEAR_GLASS.damping == _si("5.1", "gamma")
    assert LINEAR_GLASS.tangential_damping == _si("5.1", "gamma_t")
    assert GLASS.density == _si("5.2", "rho")
    assert GLASS.tangential_stiffness == _si("5.2", "k_t")
    assert GLASS.hertz_viscosity == pytest.approx(
        U.hertz_viscosity_from_thesis(_si("5.2", "eta_H")), rel=tolerance("221.35"))
    assert GLASS.tangential_damping == _si("5.2", "gamma_t")
    assert GLASS.effective_modulus == pytest.approx(_si("5.2", "E*"), rel=tolerance("2.4167e10"))
    for k, rubber in enumerate((RUBBER_1, RUBBER_2, RUBBER_3), start=1):
        assert rubber.density == _si("6.2", "rho")
        assert rubber.tangential_stiffness == _si("6.2", f"k_t{k}")
        assert rubber.hertz_viscosity == pytest.approx(
            U.hertz_viscosity_from_thesis(_si("6.2", f"eta_H{k}")),
            rel=tolerance(_row("6.2", f"eta_H{k}")["si"]))
        assert rubber.tangential_damping == _si("6.2", f"gamma_t{k}")
        e_row = _row("6.2", f"E*_{k}")
        assert rubber.effective_modulus == pytest.approx(float(e_row["si"]),
                                                         rel=tolerance(e_row["si"]))
    for table in ("5.1", "5.2", "6.2"):
        assert BACKGROUND_DAMPING == _si(table, "gamma_b")
        assert THESIS_TIME_STEP == _si(table, "dt")


@pytest.mark.parametrize("table, material", [("5.1", LINEAR_GLASS), ("5.2", GLASS),
                                             ("6.2", RUBBER_1)])
def test_simulation_hands_the_engine_the_code_column(table, material):
    # The engine of a one-sphere scene built in SI with the default THESIS units holds the
    # code column's radius, time step and mass ρ_code · 4/3 π r_code³.
    r = _row(table, "<r>")
    rho = _row(table, "rho")
    dt = _row(table, "dt")
    sim = Simulation(radius=[float(r["si"])], position=[[0.0, 0.0, 0.0]], materials=[material],
                     law="linear" if table == "5.1" else "hertz", dt=float(dt["si"]))
    assert sim.units == graindem.THESIS
    assert sim._engine.dt == pytest.approx(float(dt["code"]), rel=ROUND_OFF)
    assert sim._engine.radius[0] == pytest.approx(float(r["code"]), rel=ROUND_OFF)
    mass = float(rho["code"]) * 4 / 3 * math.pi * float(r["code"]) ** 3
    assert sim._engine.mass[0] == pytest.approx(mass, rel=ROUND_OFF)


def test_typical_linear_collision_of_section_5_3_1():
    # §5.3.1: two typical Table 5.1 particles (⟨r⟩ = 1 mm) collide with e = 0.92 and
    # t_c = 0.64 µs (eqs. 3.4, 3.5). Computed: e = 0.926, t_c = 0.643 µs; the thesis truncates
    # to two digits, so each agrees within one unit of its last printed digit.
    statement = DATA["statements"]["5.3.1"]
    m = LINEAR_GLASS.density * 4 / 3 * math.pi * 1e-3**3
    m_ij = m / 2
    eta0 = LINEAR_GLASS.damping / (2 * m_ij)
    omega = math.sqrt(LINEAR_GLASS.stiffness / m_ij - eta0**2)
    t_c = math.pi / omega
    e = math.exp(-eta0 * t_c)
    for value, printed in ((e, statement["restitution"]),
                           (t_c, statement["contact_duration_s"])):
        unit = float(Decimal(1).scaleb(Decimal(printed).normalize().as_tuple().exponent))
        assert 0 <= value - float(printed) < unit, (value, printed)
    sim = Simulation(radius=[1e-3, 1e-3], position=[[0, 0, 0], [3e-3, 0, 0]],
                     materials=[LINEAR_GLASS], law="linear", dt=THESIS_TIME_STEP)
    assert sim.min_contact_time() == pytest.approx(t_c, rel=ROUND_OFF)
