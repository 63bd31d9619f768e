"""The drill string from its geometry, and its reduction to the paper's four-inertia chain.

A geometry file describes the string as a drilling engineer knows it: the top drive, the
mud, the bit and the tally of sections from the bit up (SI numbers, or strings with a unit
such as ``"5 in"``, ``"30 ft"``, ``"10 ppg"``, converted once by :mod:`drillscope.io.units`)::

    [rig]
    top_drive_inertia = 2900.0   # kg·m²; optional top_drive_damping [N·m·s/rad]
    torque_sensor = "top_drive"  # optional: "top_drive" (default) or "string" (a torque sub)
    [mud]
    density = 1200.0             # kg/m³
    [bit]
    diameter = 0.2159            # m; optional inertia [kg·m²] (default 0), wob [N]
    [[section]]                  # from the bit up
    name = "BHA"
    length = 230.0               # m
    od = 0.1715                  # m
    id = 0.0714                  # m
    # optional: shear_modulus [Pa] (79.3e9), density [kg/m³] (7850), tool_joint [-] (1.0)
    [[section]]
    name = "drill pipe"          # the top section may omit its length: it fills to the bit depth
    od = "5 in"
    id = "4.276 in"

Optional tables: ``[damping]`` (``ratio``, the first-mode damping ratio of the string
[-], and ``mud``, the mud damping on the bit [N·m·s/rad]) and ``[friction]`` (the constants
of the bit-rock law, as in a lumped string file).

**Reduction** (:func:`reduce`). At a bit depth D the string is a continuum of sections,
each with torsional rigidity ``G·Ip`` and inertia per length ``ρ·t·Ip + ρ_mud·Ip,bore``
(``Ip = π/32 (od⁴ − id⁴)``, ``t`` the tool-joint factor on the steel, the mud in the bore
rotating with the pipe). It is cut into three elements, the bit element taking a share
``b`` of the string's torsional compliance and the two above ``(1 − b)/2`` each, so that
the chain's springs in series carry the string's static twist exactly; each element's
inertia is split half to each end (the top half of the first element joins the top drive,
the bit and its inertia take the bottom half of the last), and the inertias of the string
are then scaled by one factor so that the chain's first natural frequency, top drive held,
equals the continuum's (found by a transfer matrix, :func:`continuum_periods`); ``b``
(from 0.05 to 1/3) is the one whose chain then comes nearest the continuum's second period.
The stiff BHA falls in the last element and rotates nearly rigidly with the bit.
Damping is stiffness-proportional, ``c = τ·k`` with ``τ = 2 ζ / ω₁``: the first mode keeps
the damping ratio ``ζ`` of the paper's string (0.0457 from its cp, cc, cb, top drive held),
whose top-drive damping cr and mud damping cm are the defaults too. The collar's lateral
model takes the bottom section's mass (mud in its bore), its radius and the bit's hole, the
paper's springs and dampers, and no unbalance (``e0 = 0``: a tally says nothing of it, and
the reduction's collar node is a point of the pipe, not the BHA), so it stays centred and
out of the torsional motion; bit friction is the paper's law on ``W·R``, R the bottom
section's radius as in the paper's model. docs/model.md, section 16, gives the errors.

**Where the torque is measured** (``torque_sensor``). An EDR logs the top drive's own torque
(``"top_drive"``): the drive's inertia and bearing damping lie between it and the string, and
the chain's top inertia ``Jr`` holds both. A torque sub at the top of the string
(``"string"``) measures what the string receives: the estimator's chain then drops the
drive's inertia and bearing damping (``Jr`` is the string's own top share,
:attr:`Reduction.string`), while the simulator's plant keeps them (:attr:`Reduction.plant`).
"""

from __future__ import annotations

import math
import os
import re
import reprlib
from dataclasses import dataclass, replace
from typing import Any, Mapping

import numpy as np

from ..errors import FormatError, ParameterError
from ..io.log import MAX_WELL_DEPTH
from ..io.units import si_factor
from ..tomlio import read_toml
from .modes import chain_periods, held_chain
from .params import PAPER_FRICTION, PAPER_STRING, DrillString, Friction, string_from_doc, string_from_tables

__all__ = ["Section", "Geometry", "Reduction", "load_geometry", "geometry_from_doc", "load_string_or_geometry",
           "reduce", "continuum_periods", "chain_periods", "is_geometry", "PAPER_DAMPING_RATIO", "TORQUE_SENSORS"]

#: Where the logged surface torque is measured (module notes): the top drive's own torque
#: (its inertia between it and the string), or a torque sub at the top of the string.
TORQUE_SENSORS = ("top_drive", "string")

#: Defaults of a section: shear modulus [Pa] and density [kg/m³] of steel (API 5DP, 7C1).
STEEL_SHEAR_MODULUS = 79.3e9
STEEL_DENSITY = 7850.0


def _first_mode_damping_ratio(string: DrillString) -> float:
    """Damping ratio [-] of the chain's first mode from cp, cc, cb, top drive held."""
    M = np.diag([string.Jp, string.Jc, string.Jb])
    K = held_chain(string.kp, string.kc, string.kb)
    C = held_chain(string.cp, string.cc, string.cb)
    A = np.block([[np.zeros((3, 3)), np.eye(3)], [-np.linalg.solve(M, K), -np.linalg.solve(M, C)]])
    ev = np.linalg.eigvals(A)
    ev = ev[ev.imag > 0]
    first = ev[np.argmin(np.abs(ev))]
    return float(-first.real / abs(first))


#: First-mode damping ratio of the paper's string [-] (cp, cc, cb; top drive held): 0.0457.
PAPER_DAMPING_RATIO = _first_mode_damping_ratio(PAPER_STRING)


@dataclass(frozen=True)
class Section:
    """One section of the string (drill pipe, heavy-weight pipe, collars, a BHA tool).

    Attributes
    ----------
    name : str
        A label for messages and tables.
    length : float or None
        Length [m]; ``None`` for a top section that fills to the bit depth.
    od, id : float
        Outer and inner diameter [m].
    shear_modulus : float
        [Pa].
    density : float
        Density of the steel [kg/m³].
    tool_joint : float
        Factor [-] on the steel's inertia per length for tool joints and upsets (1 = plain
        tube; stiffness is that of the tube).
    """

    name: str
    length: float | None
    od: float
    id: float
    shear_modulus: float = STEEL_SHEAR_MODULUS
    density: float = STEEL_DENSITY
    tool_joint: float = 1.0

    @property
    def polar_moment(self) -> float:
        """Polar second moment of the tube's area ``π/32 (od⁴ − id⁴)`` [m⁴]."""
        return math.pi / 32.0 * (self.od**4 - self.id**4)

    @property
    def rigidity(self) -> float:
        """Torsional rigidity ``G·Ip`` [N·m²/rad]."""
        return self.shear_modulus * self.polar_moment

    def inertia_per_length(self, mud_density: float) -> float:
        """Rotating inertia per length [kg·m]: the steel (with tool joints) and the mud in the bore."""
        return self.density * self.tool_joint * self.polar_moment + mud_density * math.pi / 32.0 * self.id**4

    def mass_per_length(self, mud_density: float) -> float:
        """Mass per length [kg/m]: the steel (with tool joints) and the mud in the bore."""
        return (self.density * self.tool_joint * math.pi / 4.0 * (self.od**2 - self.id**2)
                + mud_density * math.pi / 4.0 * self.id**2)


@dataclass(frozen=True)
class Geometry:
    """A drill string described by its geometry (see the module docstring for the file).

    Attributes
    ----------
    sections : tuple of Section
        From the bit up; only the last (top) one may have ``length=None``.
    top_drive_inertia, bit_inertia : float
        [kg·m²].
    top_drive_damping, mud_damping : float
        Bearing damping of the top drive and mud damping on the bit [N·m·s/rad].
    mud_density : float
        [kg/m³].
    bit_diameter : float
        [m].
    wob : float
        Weight on bit [N].
    damping_ratio : float
        First-mode damping ratio of the string [-].
    friction : Friction
        Constants of the bit-rock friction law.
    source : str
        The file it was read from ("" if built in code).
    torque_sensor : str
        Where the logged torque is measured, one of :data:`TORQUE_SENSORS`.
    """

    sections: tuple[Section, ...]
    top_drive_inertia: float
    mud_density: float
    bit_diameter: float
    bit_inertia: float = 0.0
    top_drive_damping: float = PAPER_STRING.cr
    mud_damping: float = PAPER_STRING.cm
    wob: float = PAPER_STRING.wob
    damping_ratio: float = PAPER_DAMPING_RATIO
    friction: Friction = PAPER_FRICTION
    source: str = ""
    torque_sensor: str = "top_drive"

    def __post_init__(self) -> None:
        if self.torque_sensor not in TORQUE_SENSORS:
            where = f"{self.source}: " if self.source else ""
            raise ParameterError(f"{where}[rig] torque_sensor = {reprlib.repr(self.torque_sensor)} is unknown; write "
                                 "\"top_drive\" (the drive's own torque, as an EDR logs it) or \"string\" (a torque "
                                 "sub at the top of the string).")

    @property
    def fixed_length(self) -> float:
        """Length [m] of the sections whose length is given."""
        return float(sum(s.length for s in self.sections if s.length is not None))

    def lengths(self, depth: float) -> list[float]:
        """Length [m] of each section (from the bit up) with the bit at ``depth`` [m].

        Raises
        ------
        ParameterError
            When the depth is not finite and positive, when it is shallower than the
            sections of given length, or when a fully given string does not reach it.
        """
        where = f"{self.source}: " if self.source else ""
        if not (isinstance(depth, (int, float)) and math.isfinite(depth) and depth > 0):
            raise ParameterError(f"{where}bit depth {depth!r} is impossible; give a positive depth in metres.")
        if depth > MAX_DEPTH:
            raise ParameterError(f"{where}bit depth {depth:g} m is deeper than the {MAX_DEPTH:g} m of any well; give "
                                 "the bit depth in metres.")
        fixed = self.fixed_length
        top = self.sections[-1]
        if top.length is None:
            if depth <= fixed:
                raise ParameterError(
                    f"{where}bit depth {depth:g} m is not below the {fixed:g} m of sections under "
                    f"{top.name!r}; give a deeper bit depth or shorter sections.")
            return [s.length for s in self.sections[:-1]] + [depth - fixed]  # type: ignore[misc]
        if abs(depth - fixed) > 1e-6 * fixed:
            raise ParameterError(
                f"{where}bit depth {depth:g} m differs from the {fixed:g} m of the sections; omit the top "
                f"section's length so that it fills to the bit depth.")
        return [s.length for s in self.sections]  # type: ignore[misc]

    def pieces(self, depth: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Lengths [m], rigidities [N·m²/rad] and inertias per length [kg·m] from the surface down."""
        lengths = self.lengths(depth)[::-1]
        secs = self.sections[::-1]
        return (np.array(lengths, dtype=float), np.array([s.rigidity for s in secs]),
                np.array([s.inertia_per_length(self.mud_density) for s in secs]))


# ---------------------------------------------------------------------------------------------
# The continuum (transfer matrices)


def _end_residual(omega: np.ndarray, lengths: np.ndarray, rigidity: np.ndarray, inertia: np.ndarray,
                  tip: float) -> np.ndarray:
    """Torque balance at the bit of the continuum, top held, for each trial ``omega`` [rad/s].

    Twist θ and torque T are carried down from θ = 0, T = 1 at the top drive through each
    uniform section (``θ'' = −κ² θ``, ``κ = ω/c``); the bit end needs ``T = J_tip ω² θ``.
    """
    theta = np.zeros_like(omega)
    torque = np.ones_like(omega)
    for length, gip, mu in zip(lengths, rigidity, inertia):
        kappa = omega * math.sqrt(mu / gip)
        z = gip * kappa  # torsional impedance per radian of wave phase
        cos, sin = np.cos(kappa * length), np.sin(kappa * length)
        theta, torque = theta * cos + torque * sin / z, -theta * z * sin + torque * cos
    return torque - tip * omega**2 * theta


#: Deepest bit depth drillscope models [m] (:data:`drillscope.io.log.MAX_WELL_DEPTH`).
MAX_DEPTH = MAX_WELL_DEPTH
#: Most sections a geometry may list (a real tally has a few dozen; each costs work in
#: every transfer-matrix evaluation).
MAX_SECTIONS = 1000
#: Most grids of 2000 frequencies :func:`continuum_periods` searches before giving up.
MAX_SEARCH_GRIDS = 200


def continuum_periods(lengths: np.ndarray, rigidity: np.ndarray, inertia: np.ndarray, tip: float,
                      count: int = 2) -> np.ndarray:
    """The first ``count`` torsional natural periods [s] of a continuous string, top held.

    Parameters
    ----------
    lengths, rigidity, inertia : ndarray
        Per uniform section from the surface down: length [m], ``G·Ip`` [N·m²/rad] and
        rotating inertia per length [kg·m].
    tip : float
        Rigid inertia at the bit end [kg·m²].
    """
    flex = float(np.sum(lengths / rigidity))
    total = float(np.sum(lengths * inertia))
    rayleigh = 1.0 / math.sqrt(flex * (tip + total / 3.0))  # above the first mode
    transit = float(np.sum(lengths * np.sqrt(inertia / rigidity)))  # wave time over the string [s]
    step = min(rayleigh, math.pi / transit) / 50.0
    from scipy.optimize import brentq  # here: scipy.optimize takes 0.3-0.5 s to import

    if not all(math.isfinite(x) and x > 0 for x in (flex, total, rayleigh, transit, step)):
        raise ParameterError(f"the string's sections give no finite natural period (compliance {flex:.3g} rad/N·m, "
                             f"inertia {total:.3g} kg·m²); check the sections' lengths, diameters and moduli.")
    found: list[float] = []
    lo = 1e-6 * rayleigh
    for _ in range(MAX_SEARCH_GRIDS):
        if len(found) >= count:
            break
        grid = lo + step * np.arange(1, 2001)
        f = _end_residual(np.concatenate([[lo], grid]), lengths, rigidity, inertia, tip)
        for i in np.flatnonzero(np.sign(f[:-1]) * np.sign(f[1:]) < 0):
            a, b = (lo, grid[0]) if i == 0 else (grid[i - 1], grid[i])
            found.append(brentq(lambda w: float(_end_residual(np.array([w]), lengths, rigidity, inertia, tip)[0]),
                                a, b, xtol=1e-14, rtol=1e-13))
        lo = float(grid[-1])
    if len(found) < count:
        raise ParameterError(f"the search for the string's first {count} natural periods found {len(found)} in "
                             f"{MAX_SEARCH_GRIDS} grids of 2000 frequencies (the residual is not finite or does not "
                             "change sign); check the sections' lengths, diameters and moduli.")
    return 2 * np.pi / np.array(found[:count])


# ---------------------------------------------------------------------------------------------
# The reduction


@dataclass(frozen=True)
class Reduction:
    """The chain at one bit depth and the figures it was fitted to.

    Attributes
    ----------
    depth : float
        Bit depth [m].
    string : DrillString
        The lumped parameters of the paper's chain as the estimator takes them: driven by the
        logged torque where the geometry's ``torque_sensor`` measures it (the module notes).
    periods : ndarray
        First two natural periods of the chain, top held [s].
    continuum_periods : ndarray
        First two natural periods of the continuous string, top held [s].
    quarter_wave : float
        ``4 L/c``, the wave's travel time down the string and back, twice [s]
        (``Σ 4 Lᵢ/cᵢ`` over the sections).
    inertia_scale : float
        The factor [-] on the string's lumped inertias that matches the first period.
    bit_share : float
        The bit element's share [-] of the string's torsional compliance (the other two
        elements share the rest equally).
    plant : DrillString
        The chain with the top drive's inertia and bearing damping in ``Jr`` and ``cr``,
        driven by the motor's torque: the simulator's (``string`` where the torque sensor is
        the top drive's).
    """

    depth: float
    string: DrillString
    periods: np.ndarray
    continuum_periods: np.ndarray
    quarter_wave: float
    inertia_scale: float
    plant: DrillString
    bit_share: float = 1.0 / 3.0


def _element_inertias(lengths: np.ndarray, rigidity: np.ndarray, inertia: np.ndarray,
                      shares: np.ndarray) -> np.ndarray:
    """Inertia [kg·m²] of each element, from the top down, the elements taking the shares
    ``shares`` (summing to 1) of the string's torsional compliance."""
    flex = lengths / rigidity
    edges = np.concatenate([[0.0], np.cumsum(flex)])  # compliance at each section's end
    cuts = np.concatenate([[0.0], np.cumsum(shares)]) * edges[-1]
    # inertia accumulated along the compliance coordinate is piecewise linear in it
    acc = np.concatenate([[0.0], np.cumsum(lengths * inertia)])
    return np.diff(np.interp(cuts, edges, acc))


#: Range of the bit element's share of the string's compliance that :func:`reduce` searches
#: (the other two elements share the rest equally); 1/3 is the equal split.
BIT_SHARE_RANGE = (0.05, 1.0 / 3.0)


def _fitted_chain(geometry: Geometry, lengths: np.ndarray, rigidity: np.ndarray, inertia: np.ndarray,
                  target: float, bit_share: float) -> tuple[DrillString, float, float]:
    """The chain whose bit element takes ``bit_share`` of the compliance, its inertias scaled
    by the one factor that gives it the first period ``target`` [s]; that factor; and the
    string's own share of the chain's top inertia ``Jr`` [kg·m²] (the rest is the drive's)."""
    total = float(np.sum(lengths / rigidity))
    shares = np.array([0.5 * (1.0 - bit_share), 0.5 * (1.0 - bit_share), bit_share])
    kp, kc, kb = 1.0 / (shares * total)
    elem = _element_inertias(lengths, rigidity, inertia, shares)
    nodes = np.array([elem[0] / 2 + elem[1] / 2, elem[1] / 2 + elem[2] / 2, elem[2] / 2])
    bottom = geometry.sections[0]
    depth = float(np.sum(lengths))
    lateral = dict(m=bottom.mass_per_length(geometry.mud_density) * geometry.lengths(depth)[0],
                   R=bottom.od / 2.0, Rh=geometry.bit_diameter / 2.0, e0=0.0)
    base = replace(PAPER_STRING, friction=geometry.friction)

    def chain(scale: float) -> DrillString:
        Jp, Jc, Jb = scale * nodes + np.array([0.0, 0.0, geometry.bit_inertia])
        return replace(base, Jr=geometry.top_drive_inertia + scale * elem[0] / 2, Jp=float(Jp), Jc=float(Jc),
                       Jb=float(Jb), kp=float(kp), kc=float(kc), kb=float(kb), **lateral)

    def miss(log_scale: float) -> float:
        return math.log(chain_periods(chain(math.exp(log_scale)))[0] / target)

    from scipy.optimize import brentq

    # the chain's period grows as the square root of the scale (exactly so without a bit inertia)
    try:  # brentq is bounded (100 iterations) and raises when the bracket holds no root
        scale = math.exp(brentq(miss, -20.0, 20.0, xtol=1e-13))
    except (ValueError, RuntimeError, OverflowError, ZeroDivisionError):
        where = f"{geometry.source}: " if geometry.source else ""
        raise ParameterError(f"{where}no lumped chain of the geometry at {depth:g} m has the continuum's first period "
                             f"{target:.4g} s; check the sections, the bit and the top-drive inertia.") from None
    return chain(scale), scale, scale * float(elem[0]) / 2


def reduce(geometry: Geometry, depth: float) -> Reduction:
    """The paper's chain (Jr, Jp, Jc, Jb, kp, kc, kb and dampings) at bit depth ``depth`` [m].

    The bit element's share of the compliance (:data:`BIT_SHARE_RANGE`) is the one whose
    chain, its first period matched, comes nearest the continuum's second period
    (docs/model.md, 16).

    Raises
    ------
    ParameterError
        On an impossible depth (see :meth:`Geometry.lengths`).
    """
    lengths, rigidity, inertia = geometry.pieces(depth)
    target = continuum_periods(lengths, rigidity, inertia, geometry.bit_inertia)

    def second_miss(share: float) -> float:
        chain, *_ = _fitted_chain(geometry, lengths, rigidity, inertia, float(target[0]), share)
        return abs(math.log(chain_periods(chain)[1] / target[1]))

    from scipy.optimize import minimize_scalar  # off the analysis path of lumped strings

    share = float(minimize_scalar(second_miss, bounds=BIT_SHARE_RANGE, method="bounded",
                                  options={"xatol": 1e-4}).x)
    lumped, scale, own_top = _fitted_chain(geometry, lengths, rigidity, inertia, float(target[0]), share)
    tau = 2.0 * geometry.damping_ratio * target[0] / (2 * np.pi)
    lumped = replace(lumped, cr=geometry.top_drive_damping, cp=tau * lumped.kp, cc=tau * lumped.kc, cb=tau * lumped.kb,
                     cm=geometry.mud_damping, wob=geometry.wob)
    quarter = float(4.0 * np.sum(lengths * np.sqrt(inertia / rigidity)))
    sensed = lumped
    if geometry.torque_sensor == "string":  # a torque sub: the drive's inertia and bearing are above it
        sensed = replace(lumped, Jr=own_top, cr=0.0)
    return Reduction(depth=float(depth), string=sensed, periods=chain_periods(lumped)[:2],
                     continuum_periods=target, quarter_wave=quarter, inertia_scale=scale, bit_share=share,
                     plant=lumped)


# ---------------------------------------------------------------------------------------------
# Reading


_QUANTITY = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(.*?)\s*$")

#: Largest top-drive inertia a geometry may give [kg·m²]: a rig's top drive, its gearbox's
#: reflected inertia included, is a few thousand at most (the paper's Jr 930; 2,900 in the tests).
MAX_TOP_DRIVE_INERTIA = 1e5

#: key -> (SI unit, rule, what it is) of every field of a geometry file, per table.
_FIELDS: dict[str, dict[str, tuple[str, str, str]]] = {
    "rig": {"top_drive_inertia": ("kg·m²", "drive", "the top drive's inertia"),
            "top_drive_damping": ("N·m·s/rad", ">=0", "the top drive's bearing damping")},
    "mud": {"density": ("kg/m³", ">=0", "the mud density")},
    "bit": {"diameter": ("m", ">0", "the bit diameter"), "inertia": ("kg·m²", ">=0", "the bit's inertia"),
            "wob": ("N", ">=0", "the weight on bit")},
    "damping": {"ratio": ("-", "ratio", "the first-mode damping ratio"),
                "mud": ("N·m·s/rad", ">=0", "the mud damping on the bit")},
    "section": {"length": ("m", ">0", "the section length"), "od": ("m", ">0", "the outer diameter"),
                "id": ("m", ">=0", "the inner diameter"), "shear_modulus": ("Pa", ">0", "the shear modulus"),
                "density": ("kg/m³", ">0", "the steel density"),
                "tool_joint": ("-", ">=1", "the tool-joint factor")},
}
_REQUIRED = {"rig": ("top_drive_inertia",), "mud": ("density",), "bit": ("diameter",), "damping": (),
             "section": ("od", "id")}


def _quantity(where: str, key: str, value: Any, unit: str, rule: str, what: str) -> float:
    """A number in SI from a plain number or a string ``"<number> <unit>"``."""
    if isinstance(value, str) and unit not in ("-", "N·m·s/rad"):
        match = _QUANTITY.match(value)
        if match is None:
            raise ParameterError(f"{where}{key} = {value!r} is not a number with a unit; write e.g. "
                                 f"{key} = \"5 in\" or a plain number in {unit}.")
        number, spelled = float(match.group(1)), match.group(2)
        try:
            value = number * (si_factor(spelled, unit, f"{where}{key}") if spelled else 1.0)
        except FormatError:
            raise ParameterError(f"{where}{key} = {value!r} has a unit that is not a unit of {what}; "
                                 f"write it in {unit} or a unit of the same kind.") from None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ParameterError(f"{where}{key} = {value!r} is not a finite number; give {what} in {unit}"
                             f"{' or as a string with its unit' if unit not in ('-', 'N·m·s/rad') else ''}.")
    value = float(value)
    bad = {">0": not value > 0, ">=0": not value >= 0, ">=1": not value >= 1,
           "ratio": not 0 <= value < 1, "drive": not 0 < value <= MAX_TOP_DRIVE_INERTIA}[rule]
    if bad:
        need = {">0": "> 0", ">=0": ">= 0", ">=1": ">= 1", "ratio": "from 0 to below 1",
                "drive": f"> 0 and at most {MAX_TOP_DRIVE_INERTIA:g}"}[rule]
        raise ParameterError(f"{where}{key} = {value:g} is impossible for {what}; give a value {need}"
                             f"{'' if unit == '-' else f' [{unit}]'}.")
    return value


def _table(source: str, name: str, given: Any, label: str | None = None) -> dict[str, float]:
    where = f"{source}: [{label or name}] "
    if not isinstance(given, Mapping):
        raise ParameterError(f"{where}is not a table; write it as [{name}] with key = value lines.")
    keys = _FIELDS[name]
    out: dict[str, float] = {}
    for key, value in given.items():
        if (name, key) in (("section", "name"), ("rig", "torque_sensor")):  # text, not quantities
            continue
        if key not in keys:
            known = [*keys, *(("torque_sensor",) if name == "rig" else ())]
            raise ParameterError(f"{where}has unknown key {key!r}; use one of {', '.join(known)}.")
        out[key] = _quantity(where, key, value, *keys[key])
    for key in _REQUIRED[name]:
        if key not in out:
            raise ParameterError(f"{where}has no {key}; give {keys[key][2]} in {keys[key][0]}.")
    return out


#: Top-level tables of a geometry file.
GEOMETRY_TABLES = ("rig", "mud", "bit", "section", "damping", "friction")


def is_geometry(doc: Mapping[str, Any]) -> bool:
    """Whether a parsed string file is a geometry (it has ``[rig]``, ``[mud]``, ``[bit]`` or sections)."""
    return any(key in doc for key in ("rig", "mud", "bit", "section"))


def geometry_from_doc(doc: Mapping[str, Any], source: str = "") -> Geometry:
    """Build a validated :class:`Geometry` from a parsed geometry file.

    Raises
    ------
    ParameterError
        With one sentence naming the file, the table, the key and the fix.
    """
    src = source or "geometry"
    lumped = [k for k in ("string",) if k in doc]
    if lumped:
        raise ParameterError(f"{src}: holds both a lumped [string] table and a geometry; a string file holds "
                             f"one or the other, remove [string] or the geometry tables.")
    extra = sorted(set(doc) - set(GEOMETRY_TABLES))
    if extra:
        raise ParameterError(f"{src}: unknown table or key {extra[0]!r}; a geometry file holds only "
                             f"{', '.join('[' + t + ']' for t in GEOMETRY_TABLES)}.")
    for name in ("rig", "mud", "bit"):
        if name not in doc:
            raise ParameterError(f"{src}: has no [{name}] table; add it (see the geometry format in docs/formats.md).")
    rig, mud, bit = (_table(src, n, doc[n]) for n in ("rig", "mud", "bit"))
    damping = _table(src, "damping", doc.get("damping", {}))
    raw = doc.get("section")
    if not isinstance(raw, list) or not raw:
        raise ParameterError(f"{src}: has no [[section]]; list the sections from the bit up, each as [[section]].")
    if len(raw) > MAX_SECTIONS:
        raise ParameterError(f"{src}: lists {len(raw)} sections, more than the {MAX_SECTIONS} drillscope models; "
                             "join sections of the same pipe into one (a real tally has a few dozen).")
    sections = []
    for i, entry in enumerate(raw):
        label = f"section {i + 1}"
        if not isinstance(entry, Mapping):
            raise ParameterError(f"{src}: [{label}] is not a table; write each section as [[section]].")
        name = entry.get("name", label)
        if not isinstance(name, str):
            raise ParameterError(f"{src}: [{label}] name = {name!r} is not text; quote the name.")
        values = _table(src, "section", entry, f"{label} {name!r}")
        if values["id"] >= values["od"]:
            raise ParameterError(f"{src}: [{label} {name!r}] id = {values['id']:g} m is not smaller than "
                                 f"od = {values['od']:g} m; give the bore smaller than the outer diameter.")
        if "length" not in values and i != len(raw) - 1:
            raise ParameterError(f"{src}: [{label} {name!r}] has no length; only the top (last) section may "
                                 f"omit its length, give this one in m.")
        sections.append(Section(name=name, length=values.get("length"), od=values["od"], id=values["id"],
                                **{k: values[k] for k in ("shear_modulus", "density", "tool_joint") if k in values}))
    if bit["diameter"] <= sections[0].od:
        raise ParameterError(f"{src}: [bit] diameter = {bit['diameter']:g} m is not larger than the bottom "
                             f"section's od = {sections[0].od:g} m; the hole must be wider than the BHA.")
    friction = string_from_tables({}, doc.get("friction", {}), source=src).friction
    return Geometry(sections=tuple(sections), top_drive_inertia=rig["top_drive_inertia"],
                    mud_density=mud["density"], bit_diameter=bit["diameter"],
                    bit_inertia=bit.get("inertia", 0.0),
                    top_drive_damping=rig.get("top_drive_damping", PAPER_STRING.cr),
                    mud_damping=damping.get("mud", PAPER_STRING.cm), wob=bit.get("wob", PAPER_STRING.wob),
                    damping_ratio=damping.get("ratio", PAPER_DAMPING_RATIO), friction=friction, source=source,
                    torque_sensor=doc["rig"].get("torque_sensor", "top_drive"))


def load_geometry(path: str | os.PathLike[str]) -> Geometry:
    """Read a geometry file (see the module docstring).

    Raises
    ------
    ParameterError
        With one sentence naming the file, the place and the fix.
    """
    return geometry_from_doc(read_toml(_sized(path), ParameterError), str(path))


#: Largest string or geometry file read [bytes]: :data:`MAX_SECTIONS` sections take well under it.
MAX_FILE_BYTES = 1 << 20


def _sized(path: str | os.PathLike[str]) -> str | os.PathLike[str]:
    """``path``, refused before it is parsed when it is larger than :data:`MAX_FILE_BYTES`."""
    try:
        size = os.stat(path).st_size
    except OSError:
        return path  # read_toml says what is wrong with it
    if size > MAX_FILE_BYTES:
        raise ParameterError(f"{path}: is {size / 1e6:.3g} MB, larger than the {MAX_FILE_BYTES >> 20} MiB a string "
                             f"file can be (at most {MAX_SECTIONS} sections); give the string's real tally.")
    return path


def load_string_or_geometry(path: str | os.PathLike[str] | None) -> DrillString | Geometry:
    """Read a ``--string`` file: a lumped :class:`DrillString` or a :class:`Geometry`.

    ``None`` gives the paper's string. A file holds one form or the other: a geometry has
    ``[rig]``, ``[mud]``, ``[bit]`` and ``[[section]]``; a lumped file ``[string]`` and
    ``[friction]``.
    """
    if path is None:
        return PAPER_STRING
    doc = read_toml(_sized(path), ParameterError)
    if is_geometry(doc):
        return geometry_from_doc(doc, str(path))
    return string_from_doc(doc, str(path))
