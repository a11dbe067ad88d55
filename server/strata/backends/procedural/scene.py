"""The procedural scene description: dataclasses that serialise to JSON (scene_description.json).

Frames: world RUB metres, the capture camera at the origin, floor / ground
below it at y = -camera_height. An object's primitives are in its local frame
(origin at its base centre, +Y up, facing +Z), placed by position + yaw + scale.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field

SHAPES = ("box", "sphere", "cylinder", "cone", "torus", "plane", "terrain", "dome")
TEXTURES = ("plain", "wood", "brick", "grass", "water", "fabric", "marble", "tiles", "sand", "snow", "rock",
            "metal", "leaves", "bark", "asphalt", "plaster", "emissive", "glass", "stars")
DESCRIPTION_VERSION = 1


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
    camera_height: float = 1.6
    notes: list[str] = field(default_factory=list)
    version: int = DESCRIPTION_VERSION

    def to_json(self) -> str:
        return json.dumps(asdict(self), indent=1)

    @staticmethod
    def from_json(text: str) -> "SceneDescription":
        raw = json.loads(text)
        light = Lighting(**{**raw["lighting"], "lamps": [tuple(x) for x in raw["lighting"]["lamps"]]})
        objects = []
        for o in raw["objects"]:
            prims = [Primitive(p["shape"], tuple(p["center"]), tuple(p["size"]), _material(p["material"]),
                               tuple(p["rotation"])) for p in o["primitives"]]
            objects.append(SceneObject(**{**o, "position": tuple(o["position"]), "primitives": prims}))
        return SceneDescription(**{**raw, "lighting": light, "objects": objects})

    def instance(self, instance_id: int) -> SceneObject:
        for obj in self.objects:
            if obj.id == instance_id:
                return obj
        raise KeyError(instance_id)


def _material(m: dict) -> Material:
    return Material(m["texture"], tuple(m["color"]), tuple(m["color2"]) if m["color2"] is not None else None,
                    m["scale"], m["emission"])
