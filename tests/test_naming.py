"""Object names from the prompt's nouns by geometry (pipeline/naming.py), and against procedural ground truth."""

from __future__ import annotations

import dataclasses

import numpy as np

from strata.pipeline.naming import SHAPE_CLASS, kind_shapes, name_object, name_objects


def geometry(width: float, height: float, depth: float, support: str | None = "floor", above: float | None = 0.0) -> dict:
    return {"size": [width, height, depth], "support_kind": support, "above_floor": above}


def test_the_kinds_sizes_come_from_the_generator_and_read_as_real_metres() -> None:
    shapes = kind_shapes()
    assert 1.8 < shapes["sofa"].size[1] < 2.6 and 0.6 < shapes["sofa"].size[0] < 1.0  # a sofa is ~2 m long, under 1 m tall
    assert 0.65 < shapes["table"].size[0] < 0.85 and shapes["lamp"].size[0] > 1.5 and shapes["lamp"].size[1] < 0.6
    assert shapes["vase"].support == "table" and shapes["painting"].support == "hanging" and shapes["bed"].support == "floor"


def test_the_geometry_picks_among_the_prompts_nouns() -> None:
    asked = ["sofa", "table", "lamp", "plant"]
    assert name_object(geometry(2.0, 0.9, 0.9), asked)["label"] == "sofa"  # 2 m on the floor, 0.9 m tall
    assert name_object(geometry(1.4, 0.8, 0.9), asked)["label"] == "table"  # a flat top at ~0.75 m
    assert name_object(geometry(0.4, 1.9, 0.4), asked)["label"] == "lamp"  # tall and thin
    assert name_object(geometry(2.0, 1.1, 1.9), ["sofa", "bed"])["label"] == "bed"  # as long, twice as deep
    assert name_object(geometry(0.3, 0.4, 0.3, "table", 0.75), ["vase", "table_lamp", "chair"])["label"] in ("vase", "table lamp")
    named = name_object(geometry(2.0, 0.9, 0.9), asked)
    assert named["from"] == "prompt" and 0 < named["confidence"] <= 1


def test_nothing_fits_is_object_and_the_scene_types_kinds_come_second() -> None:
    assert name_object(geometry(8.0, 8.0, 8.0), ["chair"])["label"] == "object"
    assert name_object(geometry(0.5, 0.5, 0.5, None, 1.2), ["sofa"])["label"] == "object"  # hangs: no sofa does
    second = name_object(geometry(0.4, 1.9, 0.4), ["sofa"], usual=["lamp", "rug"])
    assert second["label"] == "lamp" and second["from"] == "scene type"
    # a confident fit beats a poor one
    assert name_object(geometry(2.0, 0.9, 0.9), ["sofa"])["confidence"] > name_object(geometry(3.5, 1.5, 0.9), ["sofa"])["confidence"]


def test_without_a_prompt_the_names_are_shape_classes() -> None:
    assert name_object(geometry(0.45, 0.95, 0.45), [])["label"] in {"seat", "cabinet", "bin"}
    named = name_object(geometry(0.4, 1.9, 0.4), [])
    assert named["label"] == "lamp" and named["from"] == "shape class"
    assert set(SHAPE_CLASS) == set(kind_shapes()), "every kind has a shape class"


@dataclasses.dataclass
class _Obj:
    instance: int
    label: str
    report: dict


def test_labels_a_segmenter_gave_stay_and_the_metrics_say_how_each_was_named() -> None:
    objs = [_Obj(3, "object", {"size": [2.0, 0.9, 0.9], "support_kind": "floor", "above_floor": 0.0}),
            _Obj(4, "sofa", {"size": [0.4, 1.9, 0.4], "support_kind": "floor", "above_floor": 0.0}),
            _Obj(5, "object", {})]
    metrics = name_objects(objs, "a cozy living room with a sofa and a lamp")
    assert [o.label for o in objs] == ["sofa", "sofa", "object"]
    assert metrics["names.3.from"] == "prompt" and metrics["names.5.from"] == "no geometry" and "names.4.from" not in metrics
    assert metrics["names.named"] == 1


def test_named_against_the_procedural_ground_truth(tmp_path) -> None:
    """Ground-truth instances with their labels blanked: the naming alone, on a generated living room."""
    from PIL import Image

    from strata.eval.layered import oracle_for
    from strata.pipeline.build import layers_instances
    from strata.pipeline.depth import DepthConfig
    from strata.pipeline.layered import LayeredConfig, build_layered_panorama
    from strata.pipeline.objects import ObjectConfig, extract_objects
    from strata.pipeline.panorama import PanoramaConfig, generate_panorama, read_ground_truth, write_panorama
    from strata.pipeline.segment import SegmentConfig

    prompt = "a living room with a sofa, a lamp, a coffee table and a bed"
    correct = total = 0
    for seed in (1, 2):
        folder = tmp_path / str(seed)
        config = PanoramaConfig(width=512)
        write_panorama(folder, generate_panorama(prompt, seed, config), config)
        desc, _, _ = read_ground_truth(folder)
        rgb = np.asarray(Image.open(folder / "panorama.png").convert("RGB"))
        layered = build_layered_panorama(rgb, LayeredConfig(depth=DepthConfig(), segment=SegmentConfig(backend="oracle")),
                                         oracle_for(folder, {"segment"}))
        rows = [{**r, "label": "object"} for r in layers_instances(layered)]
        ex = extract_objects(layered.rgb, layered.depth, layered.own, layered.segmentation.ids, rows, layered.depth_result.depth,
                             ObjectConfig(group_tolerance=0.0), layered.depth_result.indoor)
        name_objects(ex.objects, prompt)
        for obj in ex.objects:
            kind = desc.instance(obj.instance).kind
            if kind in ("sofa", "lamp", "coffee_table", "bed"):
                total += 1
                correct += obj.label == kind.replace("_", " ")
    assert total >= 4 and correct / total >= 0.5, (correct, total)
