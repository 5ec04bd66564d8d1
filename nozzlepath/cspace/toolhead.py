"""Toolheads in TOML: a ``[toolhead]`` table of ``[[toolhead.part]]`` solids -> a :class:`Nozzle` with parts.

The format (tip coordinates, mm and degrees; z up from the tip, x and y along the machine's X and Y)::

    [toolhead]
    name = "E3D V6"             # what reports call the head
    aperture = 0.4              # optional: the nozzle's bore (default 0.4)
    filament_diameter = 1.75    # optional (default 1.75)

    [[toolhead.part]]
    kind = "tip"                # the flat tip face: size = its diameter (0 = the paper's point tip)
    size = 1.0
    [[toolhead.part]]
    kind = "cone"               # the nozzle's cone, from the tip face up to height
    half_angle = 45
    height = 2.0
    [[toolhead.part]]
    kind = "box"                # box, slab, cylinder or hex (nozzlepath.cspace.parts)
    name = "heater block"
    size = [23, 16]
    offset = [-3.5, 0]
    height = 6.0

Exactly one cone; at most one tip (none: a point tip). A printer profile holds the same table
(``nozzlepath/gcode/profiles/*.toml``). :func:`head_dict` describes any nozzle as such a head for the reports.
"""

from __future__ import annotations

import os
import tomllib

from ..checks import shown
from ..errors import NozzleError
from ..fileio import read_input
from .nozzle import MAX_NOZZLE_FILE_BYTES, Nozzle
from .parts import PART_KINDS, Part

HEAD_KEYS = ("name", "aperture", "filament_diameter", "part")
#: kind -> the keys its table may hold, and those it must.
_PART_KEYS = {
    "tip": (("kind", "name", "size"), ("size",)),
    "cone": (("kind", "name", "half_angle", "height"), ("half_angle", "height")),
    **{k: (("kind", "name", "size", "offset", "height"), ("size", "height")) for k in PART_KINDS},
}
_PART_KEYS["slab"] = (_PART_KEYS["slab"][0] + ("axis",), ("size", "height", "axis"))


def _keys(table, allowed, where: str) -> None:
    unknown = sorted(set(table) - set(allowed))
    if unknown:
        raise NozzleError(f"{where}: unknown key(s) {', '.join(shown(k) for k in unknown[:5])}; "
                          f"valid keys: {', '.join(allowed)}")


def toolhead_from_mapping(table, source: str) -> Nozzle:
    """The head of a ``[toolhead]`` table; NozzleError naming ``source``, the part and the key otherwise."""
    if not isinstance(table, dict):
        raise NozzleError(f"{source}: [toolhead] must be a table")
    _keys(table, HEAD_KEYS, f"{source}: [toolhead]")
    name = table.get("name", "")
    if not isinstance(name, str) or not name.strip():
        raise NozzleError(f"{source}: [toolhead] needs a name (text), got {name!r}")
    raw_parts = table.get("part", [])
    if not isinstance(raw_parts, list) or not all(isinstance(p, dict) for p in raw_parts):
        raise NozzleError(f"{source}: toolhead.part must be an array of tables ([[toolhead.part]])")
    fields = {"name": name}
    for key, attr in (("aperture", "aperture_mm"), ("filament_diameter", "filament_diameter_mm")):
        if key in table:
            fields[attr] = table[key]
    parts = []
    for k, p in enumerate(raw_parts):
        kind = p.get("kind")
        where = f"{source}: toolhead.part[{k}]" + (f" ({p['name']})" if isinstance(p.get("name"), str) else "")
        if kind not in _PART_KEYS:
            raise NozzleError(f"{where}: kind must be one of {', '.join(_PART_KEYS)}, got {kind!r}")
        allowed, required = _PART_KEYS[kind]
        _keys(p, allowed, where)
        missing = [key for key in required if key not in p]
        if missing:
            raise NozzleError(f"{where}: a {kind} needs {', '.join(missing)}")
        try:
            if kind in ("tip", "cone"):
                if kind in fields:
                    raise NozzleError(f"a head has one {kind}, this is the second")
                fields[kind] = p
            else:
                size = tuple(p["size"]) if isinstance(p["size"], list) else p["size"]
                offset = tuple(p["offset"]) if isinstance(p.get("offset"), list) else p.get("offset", (0.0, 0.0))
                parts.append(Part(kind=kind, size_mm=size, height_mm=p["height"], offset_mm=offset,
                                  name=p.get("name", ""), axis=p.get("axis")))
        except NozzleError as exc:
            raise NozzleError(f"{where}: {exc}") from None
    if "cone" not in fields:
        raise NozzleError(f"{source}: the head has no cone ([[toolhead.part]] with kind = \"cone\", half_angle and "
                          "height)")
    cone, tip = fields.pop("cone"), fields.pop("tip", {"size": 0.0})
    try:
        return Nozzle(tip_diameter_mm=tip["size"], half_angle_deg=cone["half_angle"], cone_height_mm=cone["height"],
                      parts=tuple(parts), **fields)
    except NozzleError as exc:
        raise NozzleError(f"{source}: [toolhead] {exc}") from None


def load_toolhead(path) -> Nozzle:
    """The head of a TOML file's ``[toolhead]`` table (a head file, or a printer profile that has one)."""
    path = os.fspath(path)
    raw = read_input(path, "toolhead file", NozzleError, max_bytes=MAX_NOZZLE_FILE_BYTES)
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise NozzleError(f"cannot read toolhead file {path}: {str(exc)[:200]}") from None
    if "toolhead" not in data:
        raise NozzleError(f"toolhead file {path} has no [toolhead] table")
    return toolhead_from_mapping(data["toolhead"], f"toolhead file {path}")


def head_dict(nozzle: Nozzle) -> dict:
    """The head as reports name it: ``{"name", "parts": [...]}``, the parts in the file's keys (mm, degrees).

    A nozzle of the nozzle flags lists its tip, cone, shoulder (a cylinder at the cone's top) and heater block
    (a box) the same way.
    """
    parts = [{"name": "tip face", "kind": "tip", "size": nozzle.tip_diameter_mm},
             {"name": "cone", "kind": "cone", "half_angle": nozzle.half_angle_deg, "height": nozzle.cone_height_mm}]
    if nozzle.body_diameter_mm is not None:
        parts.append(Part("cylinder", nozzle.body_diameter_mm, nozzle.cone_height_mm, name="shoulder").to_dict())
    if nozzle.has_block:
        parts.append(Part("box", nozzle.block_size_mm, nozzle.block_height_mm, nozzle.block_offset_mm,
                          name="heater block").to_dict())
    parts += [p.to_dict() for p in nozzle.parts]
    return {"name": nozzle.name or "nozzle", "parts": parts}


def head_text(nozzle: Nozzle) -> str:
    """One line naming the head and its parts for people (mm, degrees), e.g. ``"E3D V6: tip face 0.8 mm, cone 40
    deg x 2 mm, heater block 16 x 20 mm at 4.5 mm"``; a point tip is said so.

    >>> head_text(Nozzle())
    'nozzle: point tip, cone 40 deg x 2 mm'
    """
    items = []
    for p in head_dict(nozzle)["parts"]:
        if p["kind"] == "tip":
            items.append(f"tip face {p['size']:g} mm" if p["size"] > 0 else "point tip")
        elif p["kind"] == "cone":
            items.append(f"cone {p['half_angle']:g} deg x {p['height']:g} mm")
        else:
            size = p["size"]
            size = " x ".join(f"{v:g}" for v in size) if isinstance(size, list | tuple) else f"{size:g}"
            items.append(f"{p['name']} {size} mm at {p['height']:g} mm")
    return f"{nozzle.name or 'nozzle'}: {', '.join(items)}"
