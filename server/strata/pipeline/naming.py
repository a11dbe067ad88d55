"""Names for extracted objects without a classifier: the prompt's nouns, chosen by what the geometry says.

Each kind the generator builds has a size in real metres (height, footprint long and short side) and a
support (the floor / ground, a table top, a wall it hangs on): read off its own primitive builders
(backends/procedural/assets.py) over a few seeds, so they are the sizes of the things the words mean.
An extracted object is scored against every candidate kind (the prompt's objects first, the scene
type's usual ones at a lower prior): a Gaussian in log size (a 2 m floor object 0.8 m tall is a sofa or
a bed, a flat top at 0.7 m a table, a tall thin one a lamp) plus a support term (on the floor, on a
table, hanging). The best kind names it, with a confidence (its posterior times how well it fits);
"object" when nothing fits. Without a prompt, the names are shape classes (seat, table, shelf, lamp,
plant-like ...), their kinds' posteriors summed.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

# shape classes for scenes without a prompt
SHAPE_CLASS = {"sofa": "seat", "armchair": "seat", "chair": "seat", "stool": "seat", "bench": "seat",
               "table": "table", "coffee_table": "table", "desk": "table", "nightstand": "table", "counter": "table",
               "shelf": "shelf", "wardrobe": "cabinet", "fridge": "cabinet", "stove": "cabinet", "bed": "bed",
               "lamp": "lamp", "street_lamp": "lamp", "table_lamp": "small thing", "vase": "small thing",
               "plant": "plant-like", "tree": "plant-like", "pine": "plant-like", "palm": "plant-like", "bush": "plant-like",
               "cactus": "plant-like", "tv": "screen", "painting": "picture", "rug": "rug", "car": "vehicle", "boat": "vehicle",
               "house": "building", "tower": "building", "rock": "rock", "fence": "fence", "hydrant": "post", "mailbox": "post",
               "trash_can": "bin", "barrel": "bin", "crate": "box", "umbrella": "umbrella", "snowman": "figure",
               "statue": "figure", "tent": "tent", "fountain": "fountain"}
# log-size spread (height, footprint long side, short side: the depth is completed, so loose) and the extracted
# objects' height bias (1.1: their 1-99 % extent over the kind's true one, median of 20 floor objects on
# bench/object_names.py seed 0 with ground-truth instances; the spreads measured there were 0.18 / 0.18 / 0.43)
SIGMA = np.array([0.2, 0.25, 0.5])
BIAS = np.array([1.1, 1.05, 1.0])
PROMPT_PRIOR, SCENE_PRIOR, OTHER_PRIOR = 1.0, 0.25, 0.02
MIN_CONFIDENCE = 0.15
MAX_MISFIT = 14.0  # the best kind's squared distance beyond this: nothing fits ("object")


@dataclass(frozen=True)
class Shape:
    size: tuple[float, float, float]  # height, long, short side (metres)
    support: str  # "floor" (floor / ground, also against a wall), "table", "hanging"


@lru_cache(maxsize=1)
def kind_shapes() -> dict[str, Shape]:
    """Every generator kind's typical size (geometric mean over 6 seeds) and support."""
    from ..backends.procedural import assets

    out = {}
    palette = None
    for kind, build in assets.KINDS.items():
        sizes, support = [], "floor"
        for seed in range(6):
            rng = np.random.default_rng(seed)
            if palette is None:
                from ..backends.procedural.layout import make_palette
                palette = make_palette(np.random.default_rng(0), [], False)[1]
            prims, _, support = build(rng, palette)
            lo, hi = assets.local_bounds(prims)
            ext = np.maximum(hi - lo, 0.02)
            sizes.append((ext[1], max(ext[0], ext[2]), min(ext[0], ext[2])))
        size = tuple(float(v) for v in np.exp(np.log(np.array(sizes)).mean(0)))
        out[kind] = Shape(size, "hanging" if kind == "painting" else "table" if support == "table" else "floor")
    return out


def observed(report: dict) -> tuple[np.ndarray, str] | None:
    """(height, long, short) and the support, from an extracted object's report; None without geometry."""
    size = report.get("size")
    if not size:
        return None
    x, y, z = (max(float(v), 0.02) for v in size)
    above = report.get("above_floor")
    kind = report.get("support_kind")
    if kind in ("floor", "ground") or (above is not None and above < 0.15):
        support = "floor"
    elif kind == "table" or (above is not None and 0.3 <= above <= 1.2 and kind is not None):
        support = "table"
    else:
        support = "hanging"
    return np.array([y, max(x, z), min(x, z)]), support


def _misfit(obs: np.ndarray, support: str, shape: Shape) -> float:
    d = float(((np.log(obs / (np.asarray(shape.size) * BIAS)) / SIGMA) ** 2).sum())
    if support != shape.support:
        d += 9.0 if "hanging" in (support, shape.support) else 4.0
    return d


def name_object(report: dict, asked: list[str], usual: list[str] = ()) -> dict:
    """-> {"label", "confidence", "from"}: the best of the prompt's kinds (``asked``, repeats for counts), the scene
    type's usual kinds, or with neither a shape class; "object" when nothing fits."""
    geo = observed(report)
    if geo is None:
        return {"label": "object", "confidence": 0.0, "from": "no geometry"}
    obs, support = geo
    shapes = kind_shapes()
    prior = {k: OTHER_PRIOR for k in shapes} if not asked else {}
    prior.update({k: SCENE_PRIOR for k in usual if k in shapes})
    prior.update({k: PROMPT_PRIOR * (1 + 0.5 * (asked.count(k) - 1)) for k in asked if k in shapes})  # "plants": more likely
    if not prior:
        return {"label": "object", "confidence": 0.0, "from": "no candidate"}
    misfit = {k: _misfit(obs, support, shapes[k]) for k in prior}
    weight = {k: prior[k] * np.exp(-0.5 * misfit[k]) for k in prior}
    total = sum(weight.values())
    if total <= 0:
        return {"label": "object", "confidence": 0.0, "from": "nothing fits"}
    if not asked and not usual:  # shape classes: their kinds' posteriors summed
        classes: dict[str, float] = {}
        for k, w in weight.items():
            classes[SHAPE_CLASS.get(k, "object")] = classes.get(SHAPE_CLASS.get(k, "object"), 0.0) + w
        label = max(classes, key=classes.get)
        best_kind = min((k for k in misfit if SHAPE_CLASS.get(k) == label), key=misfit.get)
        posterior, source = classes[label] / total, "shape class"
    else:
        best_kind = max(weight, key=weight.get)
        label, posterior = best_kind, weight[best_kind] / total
        source = "prompt" if best_kind in asked else "scene type"
    fit = float(np.exp(-max(0.0, misfit[best_kind] - 3.0) / 4.0))
    confidence = round(float(posterior) * fit, 3)
    if misfit[best_kind] > MAX_MISFIT or confidence < MIN_CONFIDENCE:
        return {"label": "object", "confidence": confidence, "from": "nothing fits", "nearest": label}
    return {"label": label.replace("_", " "), "confidence": confidence, "from": source}


GENERIC = {"object", "thing", "stuff", ""}


def name_objects(objects: list, prompt: str) -> dict:
    """Name every extracted object whose label is generic ("object", from the geometric segmenter) from
    the prompt's nouns; labels a segmenter gave (ground truth, a panoptic model) stay. -> scene.json
    metrics (names.<instance>.confidence / .from, names.named, names.mean_confidence)."""
    asked: list[str] = []
    usual: list[str] = []
    if prompt.strip():
        from ..backends.procedural.layout import ESSENTIALS
        from ..backends.procedural.vocabulary import SCENE_TYPES, parse_prompt

        parsed = parse_prompt(prompt)
        asked = list(parsed.objects)  # repeats kept: a kind asked three times is the likelier name
        usual = [k for k in SCENE_TYPES[parsed.scene_type]["defaults"] if k not in parsed.excluded]
        usual += [kind for _, _, kind in ESSENTIALS.get(parsed.scene_type, [])]
        if parsed.empty:
            usual = []
    metrics: dict = {}
    confidences = []
    for obj in objects:
        if obj.label.strip().lower() not in GENERIC:
            continue
        named = name_object(obj.report, asked, usual)
        obj.label = named["label"]
        obj.report["name"] = named
        metrics[f"names.{obj.instance}.confidence"] = named["confidence"]
        metrics[f"names.{obj.instance}.from"] = named["from"]
        if named["label"] != "object":
            confidences.append(named["confidence"])
    metrics["names.named"] = len(confidences)
    metrics["names.mean_confidence"] = round(float(np.mean(confidences)), 3) if confidences else None
    return metrics
