"""The object glossary: what each tag id is stuck on, how big it is and how to hold it (YAML)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bt_runtime.core.registry import did_you_mean
from bt_runtime.tree import yamlsource
from bt_runtime.util.errors import UserError

from .markers import aruco_dictionary

DEFAULT_GLOSSARY = Path(__file__).parent / "config" / "glossary.yaml"
_FIELDS = {"kind", "colour", "tag_id", "marker_size", "height", "width", "gripper_closing", "grasp_offset", "tag_offset",
           "yaw_symmetry", "placement", "place_area", "tag_up", "liquid", "top"}
_REQUIRED = {"tag_id", "marker_size", "height", "width"}


class GlossaryError(UserError):
    """A glossary file that cannot be read or breaks a rule; the message names the file and the field."""


@dataclass(frozen=True)
class LiquidSpec:
    """What an open container holds, as its level: inside `radius` (m), inside bottom `floor` m above its
    base; the quantity (mL) is the level times the inside cross-section, rounded to `step` mL where the
    liquid comes in portions (the simulated cell's drops; 0: not rounded); `colour` is the liquid's (RGB,
    0-255) as the camera sees it, by which a spill is told from the table, or None: a clear liquid, whose
    spill cannot be seen."""

    radius: float
    floor: float
    step: float
    colour: tuple[int, int, int] | None = None

    def millilitres(self, level: float) -> float:
        """The quantity in mL that a level of `level` m holds."""
        return 1e6 * math.pi * self.radius**2 * level


@dataclass(frozen=True)
class ObjectSpec:
    """One glossary entry (see config/glossary.yaml for the meaning of each field)."""

    name: str
    tag_id: int
    marker_size: float
    height: float
    width: float
    gripper_closing: int | None = None
    grasp_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    tag_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    yaw_symmetry: float = 360.0
    placement: str = ""
    place_area: tuple[float, float, float, float] | None = None
    tag_up: tuple[float, float, float] | None = None
    liquid: LiquidSpec | None = None
    kind: str = ""
    colour: str = ""
    top: tuple[float, float] | None = None   # (width, height) m of a narrower top (a bottle's neck)

    def to_dict(self) -> dict:
        return {"name": self.name, "kind": self.kind, "colour": self.colour, "tag_id": self.tag_id, "marker_size": self.marker_size, "height": self.height,
                "width": self.width, "gripper_closing": self.gripper_closing,
                "grasp_offset": list(self.grasp_offset), "tag_offset": list(self.tag_offset),
                "yaw_symmetry": self.yaw_symmetry, "place_area": list(self.place_area) if self.place_area else None,
                "tag_up": list(self.tag_up) if self.tag_up else None,
                "liquid": vars(self.liquid) if self.liquid else None, "top": list(self.top) if self.top else None}


class Glossary:
    """Objects by name and by tag id."""

    def __init__(self, objects: list[ObjectSpec], dictionary: str = "DICT_4X4_50", source: str = "<glossary>"):
        self.dictionary, self.source = dictionary, source
        self._by_name = {o.name: o for o in objects}
        self._by_id = {o.tag_id: o for o in objects}

    def __iter__(self):
        return iter(self._by_name.values())

    def __len__(self) -> int:
        return len(self._by_name)

    def __contains__(self, name: str) -> bool:
        return name in self._by_name

    @property
    def names(self) -> list[str]:
        return list(self._by_name)

    def get(self, name: str) -> ObjectSpec:
        if name not in self._by_name:
            raise GlossaryError(f"unknown object '{name}' (not in {self.source}); known: {', '.join(self.names)}")
        return self._by_name[name]

    def by_id(self, tag_id: int) -> ObjectSpec | None:
        """The object carrying `tag_id`, None for an id the glossary does not list."""
        return self._by_id.get(int(tag_id))

    def matching(self, **attributes: str | None) -> list[ObjectSpec]:
        """The objects (glossary order) whose attributes (`kind`, `colour`) equal those given (None: any);
        a GlossaryError naming the values the glossary has when one matches nothing at all."""
        wanted = {k: v for k, v in attributes.items() if v is not None}
        for key, value in wanted.items():
            have = sorted({getattr(o, key) for o in self if getattr(o, key)})
            if value not in have:
                hint = did_you_mean(value, have)
                raise GlossaryError(f"no object of {key} '{value}' in {self.source}{hint}; {key}s there: "
                                    f"{', '.join(have) or 'none'}")
        return [o for o in self if all(getattr(o, k) == v for k, v in wanted.items())]

    def marker_sizes(self) -> dict[int, float]:
        return {o.tag_id: o.marker_size for o in self}


def load_glossary(path: str | Path | None = None) -> Glossary:
    """Read and check a glossary file (the default cell's when `path` is None); GlossaryError if it is bad."""
    path = Path(path) if path is not None else DEFAULT_GLOSSARY
    doc, _, problems = yamlsource.load(path)  # also refuses duplicate keys (two objects of one name)
    if problems:
        raise GlossaryError(f"glossary {problems[0]}")
    return parse_glossary(doc, str(path))


def parse_glossary(doc, source: str = "<glossary>") -> Glossary:
    """Check a parsed glossary document and build the Glossary."""
    if not isinstance(doc, dict) or not isinstance(doc.get("objects"), dict) or not doc["objects"]:
        raise GlossaryError(f"{source}: expected a mapping with a non-empty 'objects' mapping")
    unknown = set(doc) - {"dictionary", "objects"}
    if unknown:
        raise GlossaryError(f"{source}: unknown top-level key(s) {', '.join(sorted(unknown))}")
    dictionary = doc.get("dictionary", "DICT_4X4_50")
    try:
        n_ids = aruco_dictionary(str(dictionary)).bytesList.shape[0]
    except UserError as exc:
        raise GlossaryError(f"{source}: dictionary: {exc}") from None
    objects, owners = [], {}
    for name, entry in doc["objects"].items():
        spec = _parse_object(str(name), entry, n_ids, f"{source}: objects.{name}")
        if spec.tag_id in owners:
            raise GlossaryError(f"{source}: objects.{name}.tag_id: {spec.tag_id} is already the tag of "
                                f"'{owners[spec.tag_id]}'")
        owners[spec.tag_id] = spec.name
        objects.append(spec)
    return Glossary(objects, str(dictionary), source)


def _parse_object(name: str, entry, n_ids: int, where: str) -> ObjectSpec:
    if not isinstance(entry, dict):
        raise GlossaryError(f"{where}: expected a mapping of fields, got {type(entry).__name__}")
    missing, unknown = _REQUIRED - set(entry), set(entry) - _FIELDS
    if missing:
        raise GlossaryError(f"{where}: missing field(s) {', '.join(sorted(missing))}")
    if unknown:
        raise GlossaryError(f"{where}: unknown field(s) {', '.join(sorted(unknown))}; allowed: {', '.join(sorted(_FIELDS))}")

    def integer(key, lo, hi):
        v = entry[key]
        if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
            raise GlossaryError(f"{where}.{key}: must be an integer {lo}..{hi}, got {v!r}")
        return v

    def length(key, lo=0.0, hi=2.0):
        v = entry[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not lo < v <= hi:
            raise GlossaryError(f"{where}.{key}: must be a length in metres in ({lo}, {hi}], got {v!r}")
        return float(v)

    def vector(key):
        v = entry.get(key, [0.0, 0.0, 0.0])
        if (not isinstance(v, list) or len(v) != 3
                or not all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in v)):
            raise GlossaryError(f"{where}.{key}: must be a list of 3 numbers (m), got {v!r}")
        return tuple(float(x) for x in v)

    def word(key):
        v = entry.get(key, "")
        if not isinstance(v, str) or (v and not v.replace("_", "").isalnum()):
            raise GlossaryError(f"{where}.{key}: must be a word (letters, digits, _), got {v!r}")
        return v

    area = entry.get("place_area")
    if area is not None:
        if (not isinstance(area, list) or len(area) != 4
                or not all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in area)
                or not (area[0] < area[1] and area[2] < area[3])):
            raise GlossaryError(f"{where}.place_area: must be [x min, x max, y min, y max] (m, object frame) with "
                                f"min < max, got {area!r}")
        area = tuple(float(x) for x in area)
    up = entry.get("tag_up")
    if up is not None:
        up = vector("tag_up")
        if not np.isclose(np.linalg.norm(up), 1.0, atol=1e-3):
            raise GlossaryError(f"{where}.tag_up: must be a unit vector (the object's up axis in the tag frame), "
                                f"got {list(up)}")
    liquid = entry.get("liquid")
    if liquid is not None:
        liquid = _parse_liquid(liquid, f"{where}.liquid", width=length("width"), height=length("height"))
    top = entry.get("top")
    if top is not None:
        width, height = length("width"), length("height")
        if (not isinstance(top, list) or len(top) != 2
                or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in top)
                or not (0 < top[0] < width and 0 < top[1] < height)):
            raise GlossaryError(f"{where}.top: must be [width, height] (m) of a top narrower than the object "
                                f"({width:g} across) and lower than it ({height:g}), got {top!r}")
        top = (float(top[0]), float(top[1]))
    closing = entry.get("gripper_closing")
    if closing is not None:
        closing = integer("gripper_closing", 0, 850)
    sym = entry.get("yaw_symmetry", 360)
    if isinstance(sym, bool) or not isinstance(sym, (int, float)) or not 0 < sym <= 360 or not np.isclose(360 / sym, round(360 / sym)):
        raise GlossaryError(f"{where}.yaw_symmetry: must be 360/k degrees for a whole k (360, 180, 90, ...), got {sym!r}")
    return ObjectSpec(name=name, tag_id=integer("tag_id", 0, n_ids - 1), marker_size=length("marker_size", hi=1.0),
                      height=length("height"), width=length("width"), gripper_closing=closing,
                      grasp_offset=vector("grasp_offset"), tag_offset=vector("tag_offset"),
                      yaw_symmetry=float(sym), placement=str(entry.get("placement", "")), place_area=area,
                      tag_up=up, liquid=liquid, kind=word("kind"), colour=word("colour"), top=top)


def _parse_liquid(entry, where: str, width: float, height: float) -> LiquidSpec:
    keys = {"radius", "floor", "step"}
    if not isinstance(entry, dict) or not keys <= set(entry) <= keys | {"colour"}:
        raise GlossaryError(f"{where}: must be a mapping of {', '.join(sorted(keys))} and optionally colour, "
                            f"got {entry!r}")
    # radius inside the width, floor inside the height (0 allowed), step any number >= 0
    for key, high, zero_ok in (("radius", width / 2, False), ("floor", height, True), ("step", math.inf, True)):
        v = entry[key]
        number = not isinstance(v, bool) and isinstance(v, (int, float)) and math.isfinite(v)
        if not number or v >= high or v < 0 or (v == 0 and not zero_ok):
            raise GlossaryError(f"{where}.{key}: must be a number in {'[' if zero_ok else '('}0, {high:g}), got {v!r}")
    colour = entry.get("colour")
    if colour is not None and (not isinstance(colour, list) or len(colour) != 3 or not all(
            isinstance(c, int) and not isinstance(c, bool) and 0 <= c <= 255 for c in colour)):
        raise GlossaryError(f"{where}.colour: must be [r, g, b], integers 0-255 (or null: a clear liquid), got {colour!r}")
    return LiquidSpec(**{key: float(entry[key]) for key in keys}, colour=None if colour is None else tuple(colour))
