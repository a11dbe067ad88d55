"""The procedural scene description: dataclasses that serialise to JSON (scene_description.json).

Frames: world RUB metres, the capture camera at the origin, floor / ground
below it at y = -camera_height. An object's primitives are in its local frame
(origin at its base centre, +Y up, facing +Z), placed by position + yaw + scale.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field

SHAPES = ("box", "sphere", "cylinder", "cone", "torus", "plane", "terrain", "dome")
TEXTURES = ("plain", "wood", "brick", "grass", "water", "fabric", "marble", "tiles", "sand", "snow", "rock",
            "metal", "leaves", "bark", "asphalt", "plaster", "emissive", "glass", "stars")
DESCRIPTION_VERSION = 2  # 2: camera height, room shape / yaw / ceiling / doorway and ground slope vary, see ``layout``


@dataclass
class Material:
    texture: str  # one of TEXTURES
    color: tuple[float, float, float]  # linear RGB, base
    color2: tuple[float, float, float] | None = None  # linear RGB, the pattern's second colour
    scale: float = 1.0  # pattern frequency, cycles per metre
    emission: float = 0.0  # emitted radiance (lamps, windows, neon)


@dataclass
class Primitive:
    """One analytic shape in its object's frame.

    box: half extents ``size``; sphere / cylinder / cone: radii x, z and half height y
    (cone apex up); torus: ``size`` = (major radius, minor radius, unused), ring in the
    local XZ plane; plane: infinite y = 0 (``size`` ignored); terrain: height field
    amplitude ``size[1]``, wavelength ``size[0]``; dome: sky sphere of radius ``size[0]``.
    """

    shape: str
    center: tuple[float, float, float]  # metres, object frame
    size: tuple[float, float, float]
    material: Material
    rotation: tuple[float, float, float] = (0.0, 0.0, 0.0)  # Euler X, Y, Z in degrees, applied X then Y then Z


@dataclass
class SceneObject:
    id: int  # instance id (1..); 0 is "nothing"
    kind: str  # vocabulary kind, e.g. "sofa" or background kinds "floor", "wall", "sky", "terrain"
    label: str  # semantic label (ADE20K-like: "sofa", "floor", "wall", "sky", ...)
    background: bool  # floor, walls, ceiling, sky, terrain, water, far mountains
    position: tuple[float, float, float]  # base centre, world metres
    yaw: float  # degrees about +Y; 0 faces +Z
    scale: float
    support: str  # "floor", "ground", "wall", "table", "none"
    primitives: list[Primitive] = field(default_factory=list)


@dataclass
class Lighting:
    time_of_day: str  # "noon", "morning", "sunset", "night", "overcast"
    sun_direction: tuple[float, float, float]  # unit, towards the sun
    sun_color: tuple[float, float, float]  # linear radiance
    sky_zenith: tuple[float, float, float]
    sky_horizon: tuple[float, float, float]
    ambient: tuple[float, float, float]
    fog_density: float  # per metre (0 = clear)
    fog_color: tuple[float, float, float]
    exposure: float = 1.0
    lamps: list[tuple[float, float, float, float, float, float, float]] = field(default_factory=list)
    """point lights: x, y, z, r, g, b (linear, intensity folded in), radius of influence"""


@dataclass
class SceneDescription:
    prompt: str
    seed: int
    scene_type: str
    indoor: bool
    styles: list[str]
    palette: str
    lighting: Lighting
    objects: list[SceneObject]
    camera_height: float = 1.6  # metres: the floor / ground at the camera's feet is at y = -camera_height
    notes: list[str] = field(default_factory=list)
    version: int = DESCRIPTION_VERSION
    layout: dict = field(default_factory=dict)
    """what the generator sampled (JSON values; benches group scenes by it):
    camera_height (m), camera_word ("low" / "standing" / "elevated" from the prompt, or None),
    room_yaw_deg, room_shape ("rectangle" / "l_shape" / "polygon"), room_polygon ([[x, z], ...] floor
    polygon, world metres, positive signed area in (x, z)), ceiling
    ("flat" / "sloped" / "vaulted"), ceiling_height_range ([min, max] m above the floor), doorway (bool),
    doorway_jambs ([[x, z], [x, z]] the opening's edges on the wall's inner face, world metres, or None),
    ground_slope_deg (outdoor ground tilt); the room keys are None outdoors"""

    interpretation: dict = field(default_factory=dict)
    """what the prompt was read as (vocabulary.ParsedPrompt.interpretation(), plus "added" / "added_why":
    the kinds the generator added that the prompt did not name, and "built": every foreground kind placed)"""

    def to_json(self) -> str:
        return json.dumps(asdict(self), indent=1)

    @staticmethod
    def from_json(text: str) -> "SceneDescription":
        raw = json.loads(text)
        version = raw.get("version", 1)
        if version not in (1, DESCRIPTION_VERSION):
            raise ValueError(f"scene description version: {version!r} is not 1..{DESCRIPTION_VERSION}")
        light = Lighting(**{**raw["lighting"], "lamps": [tuple(x) for x in raw["lighting"]["lamps"]]})
        objects = []
        for o in raw["objects"]:
            prims = [Primitive(p["shape"], tuple(p["center"]), tuple(p["size"]), _material(p["material"]),
                               tuple(p["rotation"])) for p in o["primitives"]]
            objects.append(SceneObject(**{**o, "position": tuple(o["position"]), "primitives": prims}))
        desc = SceneDescription(**{**raw, "lighting": light, "objects": objects})
        if "layout" not in raw:  # version 1: the fixed layout (axis-aligned box room, flat ceiling), read off the surfaces
            desc.layout = _v1_layout(desc)
        return desc

    def instance(self, instance_id: int) -> SceneObject:
        for obj in self.objects:
            if obj.id == instance_id:
                return obj
        raise KeyError(instance_id)


def default_layout(camera_height: float, indoor: bool) -> dict:
    return {"camera_height": float(camera_height), "camera_word": None, "room_yaw_deg": 0.0 if indoor else None,
            "room_shape": "rectangle" if indoor else None, "room_polygon": None, "ceiling": "flat" if indoor else None,
            "ceiling_height_range": None, "doorway": False, "doorway_jambs": None, "door_height": None, "ground_slope_deg": 0.0}


def _v1_layout(desc: SceneDescription) -> dict:
    layout = default_layout(desc.camera_height, desc.indoor)
    by_kind = {o.kind: o for o in desc.objects if o.background}
    floor, ceiling = by_kind.get("floor"), by_kind.get("ceiling")
    if desc.indoor and floor and ceiling and floor.primitives and ceiling.primitives:
        f, c = floor.primitives[0], ceiling.primitives[0]
        t = f.size[1]  # version 1 floor boxes overhang the walls' inner faces by their half thickness
        hx, hz = f.size[0] - t, f.size[2] - t
        x, z = f.center[0], f.center[2]
        layout["room_polygon"] = [[x - hx, z - hz], [x + hx, z - hz], [x + hx, z + hz], [x - hx, z + hz]]
        height = c.center[1] - c.size[1] + desc.camera_height
        layout["ceiling_height_range"] = [height, height]
    ground = by_kind.get("terrain")
    if ground and ground.primitives and ground.primitives[0].shape == "terrain":
        sx, _, sz = ground.primitives[0].rotation
        layout["ground_slope_deg"] = float(math.degrees(math.atan(math.hypot(sx, sz))))
    return layout


def _material(m: dict) -> Material:
    return Material(m["texture"], tuple(m["color"]), tuple(m["color2"]) if m["color2"] is not None else None,
                    m["scale"], m["emission"])
