"""Render a SceneDescription: ERP or perspective RGB, radial depth, instance ids (and with objects removed)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import raycast
from .scene import SHAPES, TEXTURES, SceneDescription


@dataclass(frozen=True)
class Camera:
    """A camera in world RUB: yaw 0 looks down -Z, positive yaw turns towards +X; pitch positive looks up."""

    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    yaw: float = 0.0  # degrees
    pitch: float = 0.0  # degrees
    fov_y: float = 90.0  # degrees, perspective only

    def rotation(self) -> np.ndarray:  # [3, 3] camera -> world (columns: right, up, back)
        y, p = np.radians(self.yaw), np.radians(self.pitch)
        ry = np.array([[np.cos(y), 0, -np.sin(y)], [0, 1, 0], [np.sin(y), 0, np.cos(y)]])  # yaw towards +X
        rx = np.array([[1, 0, 0], [0, np.cos(p), -np.sin(p)], [0, np.sin(p), np.cos(p)]])
        return ry @ rx

    def packed(self) -> np.ndarray:  # [13] position, rotation (row-major), fov
        return np.concatenate([np.asarray(self.position, np.float64), self.rotation().ravel(), [np.radians(self.fov_y)]])


@dataclass
class Render:
    rgb: np.ndarray  # [H, W, 3] uint8 sRGB
    depth: np.ndarray  # [H, W] float32 radial metres from the camera centre (inf where nothing is hit)
    instance: np.ndarray  # [H, W] int32 instance id (0 = nothing)


def _euler(rx: float, ry: float, rz: float) -> np.ndarray:
    a, b, c = np.radians([rx, ry, rz])
    mx = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    my = np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])
    mz = np.array([[np.cos(c), -np.sin(c), 0], [np.sin(c), np.cos(c), 0], [0, 0, 1]])
    return mz @ my @ mx  # X first, then Y, then Z


@dataclass
class SceneArrays:
    """The flat arrays the ray caster reads (one row per primitive / material)."""

    shape: np.ndarray  # [P] int32, index into SHAPES
    rot: np.ndarray  # [P, 3, 3] local -> world
    center: np.ndarray  # [P, 3] world metres
    size: np.ndarray  # [P, 3] per-shape sizes (SceneDescription.Primitive), object scale applied
    bound: np.ndarray  # [P, 4] bounding sphere centre + radius (radius <= 0: never culled)
    params: np.ndarray  # [P, 4] terrain: slope x, slope z
    inst: np.ndarray  # [P] int32 instance id
    mat: np.ndarray  # [P] int32 material index
    tex: np.ndarray  # [M] int32, index into TEXTURES
    c1: np.ndarray  # [M, 3] linear RGB
    c2: np.ndarray  # [M, 3]
    scale: np.ndarray  # [M]
    emit: np.ndarray  # [M]
    light: np.ndarray  # [20] see shading._shade
    lamps: np.ndarray  # [L, 7] x y z r g b radius (radius 0: the shadowed key light)
    max_instance: int

    def kernel_scene(self) -> tuple:
        return (self.shape, self.rot, self.center, self.size, self.bound, self.params, self.inst, self.mat, self.tex,
                self.c1, self.c2, self.scale, self.emit)


def pack_scene(desc: SceneDescription) -> SceneArrays:
    shapes, rots, centers, sizes, bounds, params, insts, mats = [], [], [], [], [], [], [], []
    materials: list = []
    for obj in desc.objects:
        yaw = _euler(0.0, obj.yaw, 0.0)
        base = np.asarray(obj.position, np.float64)
        for prim in obj.primitives:
            code = SHAPES.index(prim.shape)
            size = np.asarray(prim.size, np.float64) * obj.scale
            param = np.zeros(4)
            if prim.shape == "terrain":
                rot, param[:2] = np.eye(3), (prim.rotation[0], prim.rotation[2])
            else:
                rot = yaw @ _euler(*prim.rotation)
            center = base + yaw @ (np.asarray(prim.center, np.float64) * obj.scale)
            if prim.shape in ("box",):
                radius = float(np.linalg.norm(size))
            elif prim.shape in ("sphere", "cylinder", "cone"):
                radius = float(np.linalg.norm(size))
            elif prim.shape == "torus":
                radius = float(size[0] + size[1])
            else:
                radius = -1.0  # planes, terrain, dome: always tested
            shapes.append(code)
            rots.append(rot)
            centers.append(center)
            sizes.append(size)
            bounds.append([*center, radius * 1.0001 + 1e-6 if radius > 0 else -1.0])
            params.append(param)
            insts.append(obj.id)
            materials.append(prim.material)
            mats.append(len(materials) - 1)
    light = desc.lighting
    packed_light = np.array([*light.sun_direction, *light.sky_zenith, *light.sky_horizon, *light.sun_color, *light.ambient,
                             light.fog_density, *light.fog_color, light.exposure], np.float64)
    lamps = np.array(light.lamps, np.float64).reshape(-1, 7)
    return SceneArrays(
        shape=np.array(shapes, np.int32), rot=np.array(rots, np.float64).reshape(-1, 3, 3),
        center=np.array(centers, np.float64).reshape(-1, 3), size=np.array(sizes, np.float64).reshape(-1, 3),
        bound=np.array(bounds, np.float64).reshape(-1, 4), params=np.array(params, np.float64).reshape(-1, 4),
        inst=np.array(insts, np.int32), mat=np.array(mats, np.int32),
        tex=np.array([TEXTURES.index(m.texture) for m in materials], np.int32),
        c1=np.array([m.color for m in materials], np.float64).reshape(-1, 3),
        c2=np.array([m.color2 if m.color2 is not None else m.color for m in materials], np.float64).reshape(-1, 3),
        scale=np.array([m.scale for m in materials], np.float64), emit=np.array([m.emission for m in materials], np.float64),
        light=packed_light, lamps=lamps, max_instance=max(o.id for o in desc.objects),
    )


def render(desc: SceneDescription | SceneArrays, camera: Camera, width: int, height: int, *, erp: bool,
           supersample: int = 2, exclude: tuple[int, ...] | set[int] = (), salt: int = 0) -> Render:
    """Ray-cast one view. ``exclude``: instance ids rendered as if absent (with their shadows)."""
    arrays = desc if isinstance(desc, SceneArrays) else pack_scene(desc)
    if erp and width != 2 * height:
        raise ValueError(f"an equirectangular image is 2:1; got {width}x{height}")
    if not (1 <= supersample <= 8):
        raise ValueError("supersample must be 1..8")
    excluded = np.zeros(arrays.max_instance + 1, np.bool_)
    for i in exclude:
        if 0 <= i <= arrays.max_instance:
            excluded[i] = True
    rgb = np.zeros((height, width, 3), np.uint8)
    depth = np.zeros((height, width), np.float64)
    instance = np.zeros((height, width), np.int32)
    indoor_hint = arrays.light[9:12].sum() == 0
    raycast.render_kernel(raycast.CAM_ERP if erp else raycast.CAM_PERSPECTIVE, camera.packed(), width, height, supersample,
                          arrays.kernel_scene(), arrays.light, arrays.lamps, excluded, 0.8 if indoor_hint else 2.0, salt,
                          rgb, depth, instance)
    return Render(rgb, depth.astype(np.float32), instance)


def render_erp(desc, width: int, supersample: int = 2, exclude=(), position=(0.0, 0.0, 0.0)) -> Render:
    return render(desc, Camera(position=tuple(position)), width, width // 2, erp=True, supersample=supersample, exclude=exclude)


def semantic_map(desc: SceneDescription, instance: np.ndarray,  # [H, W] int instance ids
                 ) -> tuple[list[str], np.ndarray, np.ndarray]:  # label names, [H, W] label index, [H, W] background flag
    """Per-pixel semantic label (index into the returned names; 0 = "nothing") and background flag."""
    names = ["nothing"] + sorted({o.label for o in desc.objects})
    label_of = np.zeros(max(o.id for o in desc.objects) + 1, np.int32)
    background_of = np.zeros(len(label_of), np.bool_)
    for o in desc.objects:
        label_of[o.id] = names.index(o.label)
        background_of[o.id] = o.background
    return names, label_of[instance], background_of[instance]
