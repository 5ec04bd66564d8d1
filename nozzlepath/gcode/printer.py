"""Printer profiles: bed, G-code flavour, motion limits, temperatures, retraction, start and end code.

A :class:`PrinterProfile` is read from a TOML file (:func:`load_printer`) or taken from the
built-in ones in ``nozzlepath/gcode/profiles/`` (:func:`builtin_printer`, names in
:func:`builtin_names`). Start and end code are :class:`string.Template` texts: ``${name}`` is
replaced by a slicer variable (:data:`TEMPLATE_VARIABLES`), ``$$`` is a dollar sign; an unknown
name is refused. Nothing in a profile is evaluated.

Flavours and what differs between them here (:data:`FLAVOURS`):

==================  ================  ===================  ======================  ==================
flavour             ``M73`` progress  firmware retraction  acceleration            object labels
==================  ================  ===================  ======================  ==================
``marlin2``         ``M73 P R``       ``G10``/``G11``      ``M204 P T``            ``M486``
``klipper``         ``M73 P R``       ``G10``/``G11``      ``SET_VELOCITY_LIMIT``  ``EXCLUDE_OBJECT``
``reprapfirmware``  no                ``G10``/``G11``      ``M204 P T``            ``M486``
==================  ================  ===================  ======================  ==================
"""

from __future__ import annotations

import math
import os
import string
import tomllib
from dataclasses import dataclass, fields
from importlib import resources

from ..checks import number, xy_pair
from ..cspace.nozzle import Nozzle
from ..cspace.toolhead import toolhead_from_mapping
from ..errors import GCodeError, NozzleError, ParameterError
from ..fileio import read_input
from ..limits import (
    ACCEL_MM_S2,
    BED_MM,
    CLEARANCE_MM,
    CORNER_SPEED_MM_S,
    FEED_MM_MIN,
    HEIGHT_MM,
    POSITION_MM,
    RETRACT_MM,
    SPEED_MM_S,
    TEMPERATURE_C,
)
from .read import parse_gcode

FLAVOURS = ("marlin2", "klipper", "reprapfirmware")
#: Flavours whose firmware shows ``M73 P<percent> R<minutes>`` progress.
M73_FLAVOURS = ("marlin2", "klipper")

#: Variables a start or end template may use (``${name}``), with what they hold.
TEMPLATE_VARIABLES = {
    "printer_name": "the profile's name",
    "hotend_temp_c": "hotend temperature, degrees C",
    "bed_temp_c": "bed temperature, degrees C",
    "first_layer_hotend_temp_c": "hotend temperature of the first layer, degrees C",
    "first_layer_bed_temp_c": "bed temperature of the first layer, degrees C",
    "first_layer_height_mm": "first layer height (prime line height), mm",
    "fan_percent": "part fan speed, percent",
    "fan_pwm": "part fan speed, 0-255",
    "bed_min_x_mm": "bed front-left corner X, mm", "bed_min_y_mm": "bed front-left corner Y, mm",
    "bed_max_x_mm": "bed back-right corner X, mm", "bed_max_y_mm": "bed back-right corner Y, mm",
    "max_z_mm": "largest Z of the machine, mm",
    "part_min_x_mm": "part bounding box, G-code mm", "part_min_y_mm": "part bounding box, G-code mm",
    "part_max_x_mm": "part bounding box, G-code mm", "part_max_y_mm": "part bounding box, G-code mm",
    "part_min_z_mm": "part bounding box, G-code mm", "part_max_z_mm": "part bounding box, G-code mm",
    "park_z_mm": "Z to park at after the part: 10 mm above it, at most max_z_mm",
    "travel_feed_mm_min": "XY travel feed, mm/min", "z_feed_mm_min": "Z feed (the Z limit), mm/min",
    "retract_mm": "retraction length, mm", "retract_feed_mm_min": "retraction feed, mm/min",
    "accel_mm_s2": "print acceleration, mm/s^2",
}


def _text(name, value) -> str:
    if not isinstance(value, str):
        raise ParameterError(f"{name} must be text, got {type(value).__name__}")
    return value


def _check_template(name: str, text: str) -> None:
    """ParameterError for a bad ``$`` placeholder or a variable not in TEMPLATE_VARIABLES."""
    tpl = string.Template(text)
    if not tpl.is_valid():
        raise ParameterError(f"{name}: a '$' that is not ${{name}}, $name or $$ (write $$ for a dollar sign)")
    unknown = sorted(set(tpl.get_identifiers()) - set(TEMPLATE_VARIABLES))
    if unknown:
        raise ParameterError(f"{name} uses unknown variable(s) {', '.join(unknown)}; "
                             f"known: {', '.join(TEMPLATE_VARIABLES)}")


@dataclass(frozen=True)
class MotionLimits:
    """What the firmware's planner allows (mm, s): per-axis feeds and accelerations, corners, cruise.

    Parameters
    ----------
    max_velocity_mm_s : float
        Largest speed along the path (Klipper's ``max_velocity``).
    accel_mm_s2 : float
        Acceleration along the path (Klipper's ``max_accel``, Marlin's ``M204``).
    max_feed_mm_s : (x, y, z, e) floats
        Largest speed of each axis (Marlin's ``M203``; Klipper's ``max_z_velocity`` for Z).
    max_accel_mm_s2 : (x, y, z, e) floats
        Largest acceleration of each axis (Marlin's ``M201``; Klipper's ``max_z_accel``, and
        ``max_extrude_only_accel`` for E).
    square_corner_velocity_mm_s : float
        Speed through a 90 degree corner (Klipper); the junction deviation follows from it and
        ``accel_mm_s2`` (:attr:`junction_deviation_mm`, Marlin's ``M205 J``).
    minimum_cruise_ratio : float
        Klipper's share of a short move that must cruise (0.5 by default there; 0 = Marlin).
    extruder_corner_velocity_mm_s : float
        Largest instantaneous change of extruder speed at a junction (Klipper's
        ``instantaneous_corner_velocity``).
    """

    max_velocity_mm_s: float = 300.0
    accel_mm_s2: float = 3000.0
    max_feed_mm_s: tuple = (300.0, 300.0, 5.0, 25.0)
    max_accel_mm_s2: tuple = (3000.0, 3000.0, 100.0, 10000.0)
    square_corner_velocity_mm_s: float = 5.0
    minimum_cruise_ratio: float = 0.5
    extruder_corner_velocity_mm_s: float = 1.0

    def __post_init__(self):
        s = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731
        s("max_velocity_mm_s", SPEED_MM_S.check("max_velocity_mm_s", self.max_velocity_mm_s))
        s("accel_mm_s2", ACCEL_MM_S2.check("accel_mm_s2", self.accel_mm_s2))
        for name in ("max_feed_mm_s", "max_accel_mm_s2"):
            value = getattr(self, name)
            if not isinstance(value, (tuple, list)) or len(value) != 4:
                raise ParameterError(f"{name} must be four numbers (X, Y, Z, E), got {value!r}")
            bounds = SPEED_MM_S if name == "max_feed_mm_s" else ACCEL_MM_S2
            s(name, tuple(bounds.check(f"{name} {a}", v) for a, v in zip("XYZE", value, strict=True)))
        s("square_corner_velocity_mm_s", CORNER_SPEED_MM_S.check("square_corner_velocity_mm_s",
                                                                 self.square_corner_velocity_mm_s))
        s("minimum_cruise_ratio", number("minimum_cruise_ratio", self.minimum_cruise_ratio, low=0.0, high=1.0,
                                         high_open=True))
        s("extruder_corner_velocity_mm_s", CORNER_SPEED_MM_S.check("extruder_corner_velocity_mm_s",
                                                                   self.extruder_corner_velocity_mm_s))

    @property
    def junction_deviation_mm(self) -> float:
        """Marlin/Klipper junction deviation: scv^2 (sqrt 2 - 1) / accel, mm."""
        return self.square_corner_velocity_mm_s ** 2 * (math.sqrt(2.0) - 1.0) / self.accel_mm_s2

    @staticmethod
    def corner_velocity_of(junction_deviation_mm: float, accel_mm_s2: float) -> float:
        """The square corner velocity (mm/s) a Marlin junction deviation gives at ``accel_mm_s2``."""
        return math.sqrt(junction_deviation_mm * accel_mm_s2 / (math.sqrt(2.0) - 1.0))


#: Profile keys of the feeds per feature -> the run features (:data:`nozzlepath.gcode.write.FEATURE_TYPES`) they set.
FEED_KEYS = {
    "perimeter_feed_mm_min": ("perimeter", "external_perimeter", "skin_perimeter"),
    "infill_feed_mm_min": ("infill",),
    "solid_infill_feed_mm_min": ("solid_infill",),
    "shell_feed_mm_min": ("skin",),
    "top_shell_feed_mm_min": ("top_skin",),
}


@dataclass(frozen=True)
class PrinterProfile:
    """One printer: bed, flavour, motion limits, materials, retraction, fan, start and end code.

    Parameters
    ----------
    name : str
    flavour : {"marlin2", "klipper", "reprapfirmware"}
    bed_size_mm : (float, float)
        Printable X, Y extent of the bed.
    bed_origin_mm : (float, float)
        G-code X, Y of the bed's front-left corner.
    max_z_mm : float
        Largest Z the machine reaches.
    limits : MotionLimits
    hotend_temp_c, bed_temp_c, first_layer_hotend_temp_c, first_layer_bed_temp_c : float
        Temperatures, degrees C (>= 0).
    first_layer_height_mm : float
        Height of the prime line.
    retract_mm, retract_feed_mm_min : float
        Filament pulled back before a travel (>= 0) and its feed.
    z_hop_mm : float
        Least travel clearance above everything a travel passes (used as the plan's clearance
        when none is given).
    firmware_retraction : bool
        ``G10``/``G11`` instead of ``G1 E``; the firmware's own settings then apply.
    fan_percent : float
        Part fan speed from the first extruding move, 0-100.
    print_feed_mm_min, travel_feed_mm_min : float
        Default print and travel feeds (each move is still limited per axis).
    perimeter_feed_mm_min, infill_feed_mm_min, solid_infill_feed_mm_min, shell_feed_mm_min, top_shell_feed_mm_min :
    float or None
        Feeds per feature (:data:`FEED_KEYS`: perimeters, sparse infill, the body's top and bottom solid layers, the
        inner conformal shells, the top shell); None: ``print_feed_mm_min``.
    max_flow_mm3_s : float or None
        The hotend's volumetric flow limit (mm^3/s); None: no limit.
    start_gcode, end_gcode : str
        :class:`string.Template` texts (``${name}``, names in :data:`TEMPLATE_VARIABLES`).
    toolhead : Nozzle or None
        The printer's head (the TOML's ``[toolhead]`` table, :mod:`nozzlepath.cspace.toolhead`); None where the
        profile declares none. ``--toolhead printer`` uses it; the verbs' default is still the nozzle flags.
    """

    name: str
    flavour: str
    bed_size_mm: tuple
    bed_origin_mm: tuple = (0.0, 0.0)
    max_z_mm: float = 200.0
    limits: MotionLimits = MotionLimits()
    hotend_temp_c: float = 210.0
    bed_temp_c: float = 60.0
    first_layer_hotend_temp_c: float = 210.0
    first_layer_bed_temp_c: float = 60.0
    first_layer_height_mm: float = 0.2
    retract_mm: float = 1.0
    retract_feed_mm_min: float = 2100.0
    z_hop_mm: float = 0.4
    firmware_retraction: bool = False
    fan_percent: float = 100.0
    print_feed_mm_min: float = 1200.0
    travel_feed_mm_min: float = 6000.0
    perimeter_feed_mm_min: float | None = None
    infill_feed_mm_min: float | None = None
    solid_infill_feed_mm_min: float | None = None
    shell_feed_mm_min: float | None = None
    top_shell_feed_mm_min: float | None = None
    max_flow_mm3_s: float | None = None
    start_gcode: str = ""
    end_gcode: str = ""
    toolhead: Nozzle | None = None

    def __post_init__(self):
        s = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731
        s("name", _text("name", self.name))
        if self.toolhead is not None and not isinstance(self.toolhead, Nozzle):
            raise ParameterError(f"toolhead must be a Nozzle, got {type(self.toolhead).__name__}")
        if self.flavour not in FLAVOURS:
            raise ParameterError(f"flavour must be one of {', '.join(FLAVOURS)}, got {self.flavour!r}")
        s("bed_size_mm", tuple(BED_MM.check("bed_size_mm", v) for v in xy_pair("bed_size_mm", self.bed_size_mm)))
        s("bed_origin_mm", tuple(POSITION_MM.check("bed_origin_mm", v)
                                 for v in xy_pair("bed_origin_mm", self.bed_origin_mm)))
        s("max_z_mm", BED_MM.check("max_z_mm", self.max_z_mm))
        if not isinstance(self.limits, MotionLimits):
            raise ParameterError(f"limits must be a MotionLimits, got {type(self.limits).__name__}")
        for name in ("hotend_temp_c", "bed_temp_c", "first_layer_hotend_temp_c", "first_layer_bed_temp_c"):
            s(name, TEMPERATURE_C.check(name, getattr(self, name)))
        s("first_layer_height_mm", HEIGHT_MM.check("first_layer_height_mm", self.first_layer_height_mm))
        s("retract_mm", RETRACT_MM.check("retract_mm", self.retract_mm))
        s("z_hop_mm", CLEARANCE_MM.check("z_hop_mm", self.z_hop_mm))
        for name in ("retract_feed_mm_min", "print_feed_mm_min", "travel_feed_mm_min"):
            s(name, FEED_MM_MIN.check(name, getattr(self, name)))
        for name in FEED_KEYS:
            if getattr(self, name) is not None:
                s(name, FEED_MM_MIN.check(name, getattr(self, name)))
        if self.max_flow_mm3_s is not None:
            s("max_flow_mm3_s", number("max_flow_mm3_s", self.max_flow_mm3_s, low=0.0, low_open=True, high=1e4))
        if not isinstance(self.firmware_retraction, bool):
            raise ParameterError(f"firmware_retraction must be true or false, got {self.firmware_retraction!r}")
        s("fan_percent", number("fan_percent", self.fan_percent, low=0.0, high=100.0))
        for name in ("start_gcode", "end_gcode"):
            _check_template(name, _text(name, getattr(self, name)))

    def feature_feed_mm_min(self, feature: str) -> float:
        """The profile's feed (mm/min) for a run of ``feature`` (a :data:`FEED_KEYS` feature; others: the print
        feed), before any limit."""
        key = next((k for k, features in FEED_KEYS.items() if feature in features), None)
        value = None if key is None else getattr(self, key)
        return self.print_feed_mm_min if value is None else value

    @property
    def supports_m73(self) -> bool:
        return self.flavour in M73_FLAVOURS

    @property
    def bed_max_mm(self) -> tuple[float, float]:
        return (self.bed_origin_mm[0] + self.bed_size_mm[0], self.bed_origin_mm[1] + self.bed_size_mm[1])

    def accel_gcode(self) -> str:
        """The flavour's command that sets the print and travel acceleration to ``limits.accel_mm_s2``."""
        a = round(self.limits.accel_mm_s2)
        if self.flavour == "klipper":
            return (f"SET_VELOCITY_LIMIT ACCEL={a} SQUARE_CORNER_VELOCITY="
                    f"{self.limits.square_corner_velocity_mm_s:g} ; acceleration")
        return f"M204 P{a} T{a} ; acceleration (print, travel)"

    def variables(self, part_box_mm) -> dict:
        """Template variables for a part whose G-code bounding box is ``((x0, y0, z0), (x1, y1, z1))``."""
        (x0, y0, z0), (x1, y1, z1) = part_box_mm
        bx1, by1 = self.bed_max_mm
        z_feed = 60.0 * self.limits.max_feed_mm_s[2]
        values = {
            "printer_name": self.name, "hotend_temp_c": self.hotend_temp_c, "bed_temp_c": self.bed_temp_c,
            "first_layer_hotend_temp_c": self.first_layer_hotend_temp_c,
            "first_layer_bed_temp_c": self.first_layer_bed_temp_c,
            "first_layer_height_mm": self.first_layer_height_mm, "fan_percent": self.fan_percent,
            "fan_pwm": round(2.55 * self.fan_percent),
            "bed_min_x_mm": self.bed_origin_mm[0], "bed_min_y_mm": self.bed_origin_mm[1],
            "bed_max_x_mm": bx1, "bed_max_y_mm": by1, "max_z_mm": self.max_z_mm,
            "part_min_x_mm": x0, "part_min_y_mm": y0, "part_min_z_mm": z0,
            "part_max_x_mm": x1, "part_max_y_mm": y1, "part_max_z_mm": z1,
            "park_z_mm": min(self.max_z_mm, z1 + 10.0),
            "travel_feed_mm_min": min(self.travel_feed_mm_min, 60.0 * self.limits.max_velocity_mm_s,
                                      60.0 * self.limits.max_feed_mm_s[0], 60.0 * self.limits.max_feed_mm_s[1]),
            "z_feed_mm_min": z_feed, "retract_mm": self.retract_mm,
            "retract_feed_mm_min": min(self.retract_feed_mm_min, 60.0 * self.limits.max_feed_mm_s[3]),
            "accel_mm_s2": self.limits.accel_mm_s2,
        }
        return {k: _fmt(v) for k, v in values.items()}

    def render(self, which: str, part_box_mm) -> str:
        """The start or end code (``which``: "start" or "end") with the variables of ``part_box_mm`` filled in."""
        if which not in ("start", "end"):
            raise ParameterError(f"which must be 'start' or 'end', got {which!r}")
        text = self.start_gcode if which == "start" else self.end_gcode
        return string.Template(text).substitute(self.variables(part_box_mm))

    def check_fits(self, part_box_mm) -> None:
        """ParameterError with the sizes when the part's G-code bounding box leaves the bed or the Z range."""
        (x0, y0, z0), (x1, y1, z1) = part_box_mm
        (bx0, by0), (bx1, by1) = self.bed_origin_mm, self.bed_max_mm
        eps = 1e-9
        if x0 < bx0 - eps or y0 < by0 - eps or x1 > bx1 + eps or y1 > by1 + eps or z1 > self.max_z_mm + eps:
            raise ParameterError(
                f"the part does not fit printer {self.name!r}: it spans X {x0:.3f}..{x1:.3f}, Y {y0:.3f}..{y1:.3f}, "
                f"Z up to {z1:.3f} mm ({x1 - x0:.3f} x {y1 - y0:.3f} x {z1:.3f} mm), the bed X {bx0:g}..{bx1:g}, "
                f"Y {by0:g}..{by1:g}, Z up to {self.max_z_mm:g} mm (move it with --offset / --z-offset, or pick "
                "another --printer)")
        if z0 < -eps:
            raise ParameterError(f"the part reaches Z {z0:.3f} mm, below the bed of printer {self.name!r} "
                                 "(raise it with --z-offset)")


def _fmt(value) -> str:
    """Template text of a value: numbers without trailing zeros (3 decimals at most)."""
    if isinstance(value, str):
        return value
    text = f"{round(float(value), 3):.3f}".rstrip("0").rstrip(".")
    return "0" if text == "-0" else text


# TOML layout: top-level keys are PrinterProfile fields, except [limits] (MotionLimits fields;
# junction_deviation_mm may stand in for square_corner_velocity_mm_s) and [toolhead] (nozzlepath.cspace.toolhead).
_PROFILE_KEYS = {f.name for f in fields(PrinterProfile)} - {"limits"}
_LIMIT_KEYS = {f.name for f in fields(MotionLimits)} | {"junction_deviation_mm"}


def profile_from_mapping(data: dict, source: str) -> PrinterProfile:
    """A PrinterProfile from the TOML mapping of a profile file; ParameterError naming ``source`` and the key."""
    if not isinstance(data, dict):
        raise ParameterError(f"{source}: a printer profile must be a TOML table")
    data = dict(data)
    limits = data.pop("limits", {})
    unknown = sorted(set(data) - _PROFILE_KEYS)
    if not isinstance(limits, dict):
        raise ParameterError(f"{source}: [limits] must be a table")
    unknown += [f"limits.{k}" for k in sorted(set(limits) - _LIMIT_KEYS)]
    if unknown:
        raise ParameterError(f"{source}: unknown key(s) {', '.join(unknown)}")
    limits = dict(limits)
    if "toolhead" in data:
        try:
            data["toolhead"] = toolhead_from_mapping(data["toolhead"], source)
        except NozzleError as exc:
            raise ParameterError(str(exc)) from None
    try:
        if "junction_deviation_mm" in limits:
            if "square_corner_velocity_mm_s" in limits:
                raise ParameterError("give junction_deviation_mm or square_corner_velocity_mm_s, not both")
            jd = CLEARANCE_MM.check("junction_deviation_mm", limits.pop("junction_deviation_mm"))
            accel = ACCEL_MM_S2.check("accel_mm_s2", limits.get("accel_mm_s2", MotionLimits.accel_mm_s2))
            limits["square_corner_velocity_mm_s"] = MotionLimits.corner_velocity_of(jd, accel)
        for key in ("max_feed_mm_s", "max_accel_mm_s2"):
            if key in limits and isinstance(limits[key], list):
                limits[key] = tuple(limits[key])
        for key in ("bed_size_mm", "bed_origin_mm"):
            if key in data and isinstance(data[key], list):
                data[key] = tuple(data[key])
        if "name" not in data or "flavour" not in data or "bed_size_mm" not in data:
            raise ParameterError("a profile needs name, flavour and bed_size_mm")
        profile = PrinterProfile(limits=MotionLimits(**limits), **data)
        _check_code(profile)
        return profile
    except ParameterError as exc:
        raise ParameterError(f"{source}: {exc}") from None


def _check_code(profile: PrinterProfile) -> None:
    """ParameterError naming ``start_gcode`` or ``end_gcode`` and its line where the code, rendered for a part on
    the bed's middle, is G-code nozzlepath cannot read (so it is found before any slicing, not in the output)."""
    (bx0, by0), (bx1, by1) = profile.bed_origin_mm, profile.bed_max_mm
    cx, cy = 0.5 * (bx0 + bx1), 0.5 * (by0 + by1)
    box = ((cx - 1.0, cy - 1.0, 0.0), (cx + 1.0, cy + 1.0, min(1.0, profile.max_z_mm)))
    for key, which in (("start_gcode", "start"), ("end_gcode", "end")):
        try:
            parse_gcode(profile.render(which, box), source=key)
        except GCodeError as exc:
            raise ParameterError(str(exc)) from None


def load_printer(path) -> PrinterProfile:
    """Read a printer profile TOML file; ParameterError naming the file and what is wrong."""
    path = os.fspath(path)
    raw = read_input(path, "printer profile", ParameterError)
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ParameterError(f"cannot read printer profile {path}: {exc}") from None
    except RecursionError:  # arrays or tables nested thousands deep
        raise ParameterError(f"cannot read printer profile {path}: its values are nested too deeply "
                             "(no profile key holds more than a list of numbers)") from None
    return profile_from_mapping(data, path)


def builtin_names() -> tuple[str, ...]:
    """Names of the built-in profiles (files ``profiles/NAME.toml``), sorted."""
    files = resources.files("nozzlepath.gcode").joinpath("profiles").iterdir()
    return tuple(sorted(f.name[:-5] for f in files if f.name.endswith(".toml")))


def builtin_printer(name: str) -> PrinterProfile:
    """The built-in profile ``name``; ParameterError listing the names otherwise."""
    if name not in builtin_names():
        raise ParameterError(f"no built-in printer {name!r}; built-in: {', '.join(builtin_names())} "
                             "(or a .toml file, or 'none')")
    text = resources.files("nozzlepath.gcode").joinpath("profiles", f"{name}.toml").read_text("utf-8")
    return profile_from_mapping(tomllib.loads(text), f"built-in printer {name}")


#: The printer of ``--printer`` when none is given.
DEFAULT_PRINTER = "generic-marlin"


def resolve_printer(spec: str | None) -> PrinterProfile | None:
    """``--printer``'s value: a built-in name, a ``.toml`` file, or ``"none"`` (None: a bare toolpath)."""
    spec = DEFAULT_PRINTER if spec is None else spec
    if spec == "none":
        return None
    if spec.endswith(".toml"):
        return load_printer(spec)
    return builtin_printer(spec)
