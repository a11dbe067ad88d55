"""A panorama -> the layered panorama -> lifted Gaussians -> the scene bundle, in one scene folder.

What `strata generate` and the server's jobs run after the panorama exists. Ground truth (when the
procedural backend wrote one) is never read here.
"""

from __future__ import annotations

import dataclasses
import json
import re
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..bundle.manifest import write_manifest
from ..bundle.scene_bundle import MANIFEST, load_bundle_splats
from ..bundle.splats import Splats
from ..eval.capture import CaptureConfig, capture_fidelity, capture_views, reference_views, size_for
from .capture import CaptureRefineConfig, CaptureSolveConfig, ScenePart, merged, refine_parts, solve_parts
from .errors import StageError
from .fit import FitConfig, backend_name, fit_lifted, step_for
from .layered import LayeredConfig, LayeredPanorama, build_layered_panorama, write_layered
from .keyframes import KeyframeConfig, run_keyframes
from .keyframes import summary as keyframes_summary
from .lift import LiftConfig, lift_layers
from .naming import name_objects
from .objects import ObjectConfig, extract_objects
from .scene_writer import write_scene_bundle
from .superres import SuperResConfig, record_superres, superres_layers, superres_metrics
from .walkable import WalkableConfig, scene_walkable


REVERT_DB = 0.05  # a fit or a colour solve that lowers the capture-point PSNR by more than this is undone


@dataclass(frozen=True)
class BuildConfig:
    layered: LayeredConfig = field(default_factory=LayeredConfig)
    lift: LiftConfig = field(default_factory=LiftConfig)
    objects: ObjectConfig = field(default_factory=ObjectConfig)
    # the fit is off by default: after the colour solve it costs the capture view 1-3 dB (street 33.9 -> 30.7,
    # living room 30.9 -> 30.4 at 1024) and gains nothing measurable off-centre; BuildConfig(fit=FitConfig()) runs it
    fit: FitConfig = field(default_factory=lambda: FitConfig(enabled=False))
    capture: CaptureSolveConfig = field(default_factory=CaptureSolveConfig)
    # colours, opacities and sizes refined against the panorama (means and rotations fixed): automatic = 300
    # iterations with gsplat (CUDA), 3 on the CPU up to 1024 px wide and none wider (capture.REFINE_CPU_*); --refine N
    refine: CaptureRefineConfig = field(default_factory=CaptureRefineConfig)
    superres: SuperResConfig = field(default_factory=SuperResConfig)  # far layers x2 before the lift (off: bench/superres_layers.py)
    walkable: WalkableConfig = field(default_factory=WalkableConfig)  # scene.json "walkable" (strata.ops.walkable)
    keyframes: KeyframeConfig = field(default_factory=KeyframeConfig)  # disocclusions filled from keyframes (strata.pipeline.keyframes); count 0: off
    check: str = "stages"  # the capture-point check: "stages" (after lift, fit, capture solve and on the written bundle), "final" (the bundle only), "off"

    def validate(self) -> None:
        if self.check not in ("stages", "final", "off"):
            raise StageError("build.check", f"{self.check!r} must be 'stages', 'final' or 'off'")
        self.capture.validate()
        self.refine.validate()
        self.keyframes.validate()
        self.superres.validate()


def scene_id_for(folder: Path) -> str:
    """A bundle id from a folder name (lower-case letters, digits, '-' and '_'; at most 64)."""
    slug = re.sub(r"[^a-z0-9_-]+", "-", Path(folder).resolve().name.lower()).strip("-_")[:64]
    return slug if slug and slug[0].isalnum() else "scene"


def build_scene(folder: Path, rgb: np.ndarray, scene_id: str, prompt: str, settings: dict,
                config: BuildConfig = BuildConfig(), progress=None, oracle=None, layered: LayeredPanorama | None = None) -> dict:
    """-> a summary: layer count, Gaussians per layer, seconds per stage. ``oracle``: ground truth for
    ablations only (``strata.eval.layered.oracle_for``), used by the stages whose backend is "oracle".
    ``layered``: the layered panorama already built by ``build_layers`` (a resumed job's checkpoint)."""
    def report(stage: str, fraction: float) -> None:
        if progress is not None:
            progress(stage, fraction)

    config.validate()
    if layered is None:
        layered = build_layers(folder, rgb, prompt, config, oracle, progress=lambda s, f: report(s, 0.8 * f))
    config = with_prompt_camera(config, prompt)
    report("objects", 0.8)
    objects = dataclasses.replace(config.objects, lift=config.lift)  # objects' surfaces lifted as the layers are
    if config.layered.segment.backend == "oracle":  # ground-truth instances are whole objects: nothing to join
        objects = dataclasses.replace(objects, group_tolerance=0.0)
    extraction = extract_objects(layered.rgb, layered.depth, layered.own, layered.segmentation.ids,
                                 layers_instances(layered), layered.depth_result.depth, objects,
                                 layered.depth_result.indoor) if objects.enabled else None
    report("lift", 0.85)
    sr = superres_layers(layered.rgb, layered.depth, extraction.own if extraction else layered.own, config.superres, config.lift.max_width)
    record_superres(folder, sr.report)
    start = time.perf_counter()
    lifted = lift_layers(sr.rgb, sr.depth, sr.own, config.lift, others=sum(o.splats.count for o in extraction.objects) if extraction else 0)
    lift_s = time.perf_counter() - start
    seconds = {**layered.seconds, "objects": extraction.seconds if extraction else 0.0, "superres": sr.report.get("seconds", 0.0), "lift": round(lift_s, 3)}
    # the capture-point invariant, checked after every stage against the panorama the stages started from
    reference = layered.rgb[-1]
    checks: dict[str, dict] = {}
    stage_check = CaptureConfig(lpips=False, max_size=256)
    stage_refs: list[np.ndarray] = []  # the panorama's views, resampled once for every stage's check
    last_check: dict = {}  # the last checked scene's parts and renders: a stage that only appends is drawn again where it adds

    def check(stage: str) -> None:
        if config.check == "stages":
            start = time.perf_counter()
            if not stage_refs:
                stage_refs.extend(reference_views(reference, capture_views(stage_check.fov), size_for(reference.shape[1], stage_check)))
            parts = scene_parts(lifted, extraction)
            added = appended_rows(last_check["parts"], parts) if last_check else None
            score = capture_fidelity(merged(parts), reference, stage_check, references=stage_refs, keep_renders=True,
                                     since=(last_check["renders"], added) if added is not None else None)
            last_check.update(parts=snapshot(parts), renders=score.pop("renders"))
            checks[stage] = {k: score[k] for k in ("psnr", "psnr_min", "ssim", "holes", "gaussians_per_pixel")}
            seconds[f"check_{stage}"] = round(time.perf_counter() - start, 3)
    check("lift")

    def last_kept(earlier: tuple[str, ...]) -> dict | None:  # the check of the last stage kept of ``earlier`` (latest first)
        return next((checks[k] for k in earlier if k in checks and not checks[k].get("reverted")), None)

    def keep_or_undo(stage: str, before: list[ScenePart], earlier: tuple[str, ...]) -> None:
        """The capture-point invariant: a stage whose check falls below the last kept earlier stage's is undone."""
        last = last_kept(earlier)
        if stage in checks and last is not None and checks[stage]["psnr"] < last["psnr"] - REVERT_DB:
            set_scene_parts(lifted, extraction, before)
            checks[stage]["reverted"] = 1
    fit_backend = None
    if config.fit.enabled and config.fit.iterations:
        report("fit", 0.88)
        start = time.perf_counter()
        unfitted = [x.splats for x in lifted]
        fit_scene(lifted, layered, extraction, config.fit)
        seconds["fit"] = round(time.perf_counter() - start, 3)
        fit_backend = backend_name(step_for(config.fit))  # "auto" as resolved on this machine
        check("fit")
        if "fit" in checks and checks["fit"]["psnr"] < checks["lift"]["psnr"] - REVERT_DB:
            # a stage that breaks the capture-point invariant is not kept: the fit (its views are coarser
            # than the panorama) can trade the capture view for its own loss, outdoors by up to 2 dB
            for x, s in zip(lifted, unfitted):
                x.splats = s
            checks["fit"]["reverted"] = 1
    capture_report = None
    if config.capture.enabled:
        report("capture", 0.93)
        start = time.perf_counter()
        before = scene_parts(lifted, extraction)
        parts, capture_report = solve_parts(before, reference, config.capture)
        set_scene_parts(lifted, extraction, parts)
        seconds["capture"] = round(time.perf_counter() - start, 3)
        check("capture")
        # the held-out views inside the solve can accept a step the capture check does not: then it is undone
        keep_or_undo("capture", before, ("fit", "lift"))
    keyframes_report = None
    if config.keyframes.resolved(reference.shape[1]):
        report("keyframes", 0.94)
        start = time.perf_counter()
        before = scene_parts(lifted, extraction)
        # the background's backdrop (its first Gaussians) stays out of the hole probes; a fit may reorder them
        backdrop = 0 if config.fit.enabled and config.fit.iterations else lifted[0].report.get("backdrop", 0)
        parts, keyframes_report = run_keyframes(before, len(lifted), layered, config.layered.depth, config.walkable, config.keyframes, folder,
                                                backdrop=backdrop)
        seconds["keyframes"] = round(time.perf_counter() - start, 3)
        set_scene_parts(lifted, extraction, parts)
        check("keyframes")
        last = last_kept(("capture", "fit", "lift"))
        if config.capture.enabled and keyframes_report.get("added", 0) and (
                "keyframes" not in checks or last is None or checks["keyframes"]["psnr"] < last["psnr"] - REVERT_DB):
            # the new Gaussians the capture point sees (on its visible surface, or through a surface's last
            # few per cent of alpha) change what its pixels blend: where that costs it, the colours are solved
            # again over everything, from the first solve's (1024 px, four rooms: 0.5-1.8 dB lost and the stage
            # undone before; now kept, and 0.4-1.0 dB above the first solve)
            start = time.perf_counter()
            parts, resolve = solve_parts(parts, reference, config.capture)
            keyframes_report["capture_solve"] = {**resolve, "psnr_before": checks.get("keyframes", {}).get("psnr")}
            set_scene_parts(lifted, extraction, parts)
            seconds["capture_keyframes"] = round(time.perf_counter() - start, 3)
            check("keyframes")
        keep_or_undo("keyframes", before, ("capture", "fit", "lift"))
    refine_report = None
    # the refinement last, over everything the capture point sees, the keyframes' Gaussians included: before
    # the keyframes, their second solve undid part of its gain and the stage fell below its check and was undone
    # (256 px living room: refined 40.54 dB, keyframes re-solved 40.10); after them both stand (1024, five inputs:
    # stage kept on all five, capture point +1.2..1.8 dB over the keyframes' check)
    refine_iterations, _ = config.refine.resolved(reference.shape[1])
    refine_size, stage_size = size_for(reference.shape[1], CaptureConfig()), size_for(reference.shape[1], stage_check)
    full_refs: list[np.ndarray] = []  # the panorama's views at the capture views' own size, once (the refinement's judge, the bundle's check)

    def judge_refine(before: list[ScenePart], after: list[ScenePart]) -> None:
        """The refinement judged at the capture views' own resolution where the stage checks are coarser (2048 px:
        512 against 256): a coarser view point-samples the sharper refined Gaussians into aliasing and scores them
        below the unrefined ones (granite lake photo at 2048, 3 iterations: 256 px 35.00 -> 34.55 dB, so undone,
        while its own views went 35.24 -> 37.30). Before against after, both drawn at that size."""
        start = time.perf_counter()
        judge = CaptureConfig(lpips=False)
        full_refs.extend(reference_views(reference, capture_views(judge.fov), refine_size))
        was, now = (capture_fidelity(merged(p), reference, judge, references=full_refs)["psnr"] for p in (before, after))
        checks["refine"].update(judged_size=refine_size, judged_psnr_before=was, judged_psnr=now)
        if now < was - REVERT_DB:
            set_scene_parts(lifted, extraction, before)
            checks["refine"]["reverted"] = 1
        seconds["check_refine"] = round(seconds.get("check_refine", 0.0) + time.perf_counter() - start, 3)

    if refine_iterations:
        report("refine", 0.945)
        start = time.perf_counter()
        before = scene_parts(lifted, extraction)
        parts, refine_report = refine_parts(before, reference, config.refine, refine_iterations)
        set_scene_parts(lifted, extraction, parts)
        seconds["refine"] = round(time.perf_counter() - start, 3)
        check("refine")
        if "refine" in checks and refine_size != stage_size:
            judge_refine(before, parts)
        else:
            keep_or_undo("refine", before, ("keyframes", "capture", "fit", "lift"))
    report("bundle", 0.95)
    folder = Path(folder)
    names = name_objects(extraction.objects, prompt) if extraction else {}  # "object" -> the prompt's nouns, by geometry
    manifest = write_scene_bundle(folder, scene_id, prompt, {**settings, "lift_detail": config.lift.detail,
                                                             "fit_iterations": config.fit.iterations if config.fit.enabled else 0},
                                  lifted, extraction)
    manifest["metrics"].update(depth_metrics(layered.depth_result))
    manifest["metrics"].update(names)
    manifest["metrics"].update(superres_metrics(sr.report))
    if fit_backend:
        manifest["metrics"]["fit_backend"] = fit_backend
    walkable, seconds["walkable"] = scene_walkable(layered, config.layered.depth, config.walkable)
    if walkable is not None:
        manifest["walkable"] = walkable
    write_manifest(folder / MANIFEST, manifest)
    if config.check != "off":
        start = time.perf_counter()
        _, stored = load_bundle_splats(folder)
        full = CaptureConfig()
        same = bool(stage_refs) and size_for(reference.shape[1], full) == size_for(reference.shape[1], stage_check) and full.fov == stage_check.fov
        final = capture_fidelity(stored, reference, full, references=stage_refs if same else full_refs or None)
        checks["bundle"] = {k: v for k, v in final.items() if k != "per_view"}
        seconds["check_bundle"] = round(time.perf_counter() - start, 3)
        manifest["metrics"].update(flat_metrics("capture", checks))
        if capture_report is not None:
            manifest["metrics"].update(flat_metrics("capture_solve", capture_report))
        if refine_report is not None:
            manifest["metrics"].update(flat_metrics("capture_refine", refine_report))
        if keyframes_report is not None:
            manifest["metrics"].update(flat_metrics("keyframes", {**keyframes_summary(keyframes_report),
                                                                  "reverted": checks.get("keyframes", {}).get("reverted", 0)}))
            if "capture_solve" in keyframes_report:
                manifest["metrics"].update(flat_metrics("capture_solve_keyframes", keyframes_report["capture_solve"]))
        write_manifest(folder / MANIFEST, manifest)
    return {"layers": layered.count, "gaussians": [x.splats.count for x in lifted],
            "objects": len(extraction.objects) if extraction else 0, "seconds": seconds, "capture": checks}


def build_layers(folder: Path, rgb: np.ndarray, prompt: str, config: BuildConfig = BuildConfig(), oracle=None,
                 progress=None) -> LayeredPanorama:
    """build_scene's first stage on its own (the server's jobs checkpoint it: strata.pipeline.job_stages):
    the layered panorama, written under ``layers/``."""
    config = with_prompt_camera(config, prompt)
    layered = build_layered_panorama(rgb, config.layered, oracle, progress=progress)
    write_layered(Path(folder), layered, config.layered)
    return layered


def with_prompt_camera(config: BuildConfig, prompt: str) -> BuildConfig:
    """The prompt's camera words ("low angle", "from a balcony": the same phrases the generator obeys)
    set the depth stage's default camera height -- used only where the image measures none (outdoors,
    a room without a ceiling edge) and named as the cue that decided."""
    from ..backends.procedural.layout import CAMERA_RANGES
    from ..backends.procedural.vocabulary import parse_prompt

    prior = config.layered.depth.prior
    if prior.camera_height is not None or not prompt:
        return config
    parsed = parse_prompt(prompt)
    if parsed.camera is None:
        return config
    lo, hi = CAMERA_RANGES[parsed.camera]
    prior = dataclasses.replace(prior, default_camera_height=round((lo + hi) / 2, 3),
                                default_camera_source=f"the prompt says '{parsed.camera_phrase}'")
    depth = dataclasses.replace(config.layered.depth, prior=prior)
    return dataclasses.replace(config, layered=dataclasses.replace(config.layered, depth=depth))


def depth_metrics(depth) -> dict:
    """What decided the scene's scale, for scene.json: the camera height and its cue (the full cue list
    with confidences and notes is in layers/layers.json, "geometry")."""
    decided = next((c for c in reversed(depth.cues) if "decided" in c), {})
    cue = next((c for c in depth.cues if c.get("cue") == decided.get("decided")), {})
    return {"depth.camera_height": round(float(depth.camera_height), 4), "depth.camera_height_from": decided.get("decided", "default"),
            "depth.camera_height_confidence": cue.get("confidence"), "depth.indoor": int(bool(depth.indoor)),
            "depth.walls": len((depth.room or {}).get("lines", [])) or None, "depth.ceiling": (depth.room or {}).get("ceiling")}


def flat_metrics(prefix: str, values: dict) -> dict:
    """scene.json metrics are flat scalars: {"bundle": {"psnr": 31.2}} -> {"capture.bundle.psnr": 31.2}."""
    out = {}
    for k, v in values.items():
        if isinstance(v, dict):
            out.update(flat_metrics(f"{prefix}.{k}", v))
        elif v is None or isinstance(v, (int, float, str)):
            out[f"{prefix}.{k}"] = v
    return out


def scene_parts(lifted, extraction) -> list[ScenePart]:
    """The layers (world frame) and the objects (local frame + transform), as the bundle will hold them."""
    parts = [ScenePart(x.splats) for x in lifted]
    for obj in (extraction.objects if extraction else []):
        parts.append(ScenePart(obj.splats, obj.transform))
    return parts


def appended_rows(before: list[ScenePart], after: list[ScenePart]) -> np.ndarray | None:
    """-> [N] bool over ``merged(after)``'s rows: those ``after`` appended to ``before``'s parts (every part's
    first rows, as far as a render reads them, and its transform unchanged); None when ``after`` changed anything else."""
    if len(before) != len(after):
        return None
    added = []
    for b, a in zip(before, after):
        n = b.splats.count
        if a.splats.count < n or _transform_key(a.transform) != _transform_key(b.transform):
            return None
        if any(not np.array_equal(getattr(a.splats, key)[:n], getattr(b.splats, key)) for key in RENDERED):
            return None
        if a.splats.count:
            added.append(np.arange(a.splats.count) >= n)
    return np.concatenate(added) if added else np.zeros(0, bool)


RENDERED = ("positions", "scales", "rotations", "colors", "alphas")  # what a capture-point render reads of a Splats


def snapshot(parts: list[ScenePart]) -> list[ScenePart]:
    """Copies of what a render reads (a stage may change its arrays in place: ``appended_rows`` must see it)."""
    return [ScenePart(Splats(*(getattr(p.splats, k).copy() for k in RENDERED)), json.loads(_transform_key(p.transform) or "null"))
            for p in parts]


def _transform_key(transform: dict | None) -> str | None:
    return None if transform is None else json.dumps(transform, sort_keys=True, default=lambda v: np.asarray(v).tolist())


def set_scene_parts(lifted, extraction, parts: list[ScenePart]) -> None:
    for x, p in zip(lifted, parts):
        x.splats = p.splats
    for obj, p in zip(extraction.objects if extraction else [], parts[len(lifted):]):
        obj.splats = p.splats


def fit_scene(lifted, layered, extraction, config: FitConfig) -> None:
    """Fit the lifted layers in place (``strata.pipeline.fit``); objects' pixels (cut out into their own
    assets) carry no loss in the layers' views."""
    own = extraction.own if extraction else layered.own
    objects = extraction.objects if extraction else []
    ignore = [np.logical_or.reduce([o.mask for o in objects if o.layer <= layer] or [np.zeros(own[0].shape, bool)])
              for layer in range(len(lifted))]
    fitted, reports = fit_lifted([x.splats for x in lifted], layered.rgb, layered.depth, own, config, ignore=ignore)
    for x, s, r in zip(lifted, fitted, reports):
        x.splats, x.report["fit"] = s, r


def layers_instances(layered) -> list[dict]:
    """The instance rows of layers.json (id, label, background, depth_m, layer)."""
    plan = layered.plan
    return [{**row, "depth_m": plan.asset_depth.get(row["id"]), "layer": plan.asset_layer.get(row["id"], 0)}
            for row in layered.segmentation.to_json()]
