"""The ``strata`` command line. Scripts depend on it: keep flags stable."""

from __future__ import annotations

import argparse
import json
import logging
import secrets
import sys
from pathlib import Path

from .bundle import BundleFormatError, SpzWriteOptions, decode_splats, encode_splats, sniff_format
from .bundle.spz import decode_spz


def _repo_root() -> Path:
    return Path(__file__).resolve().parents[2]


def cmd_serve(args: argparse.Namespace) -> int:
    from aiohttp import web

    from .api.app import create_app
    from .api.config import RayConfig, ServerConfig

    web_dist = None if args.no_viewer else Path(args.web_dist)
    token = args.token
    if token is None and args.host not in ("127.0.0.1", "localhost", "::1"):
        token = secrets.token_urlsafe(18)  # reachable from other machines: editing needs a token by default
        print(f"strata: editing and deleting need the header 'Authorization: Bearer {token}'", flush=True)
    try:
        models = _models(args)
        from .pipeline.models_config import layered_config, panorama_fields

        layered_config(models)  # a bad field fails here, at start-up, not in the first job
        if "panorama" in models:
            panorama_fields("diffusion", models)
        _depth_choice(args, models)  # likewise a missing FastDepth
    except ValueError as exc:  # ModelError: names the models file's field
        print(f"strata: error: {exc}", file=sys.stderr)
        return 2
    ray = RayConfig(address=args.ray_address, num_cpus=args.ray_cpus, stage_cpus=args.ray_stage_cpus, cuda_gpus=args.ray_cuda_gpus,
                    cuda_stages=tuple(s for s in args.ray_cuda_stages.split(",") if s), gpu_resource=args.ray_gpu_resource)
    config = ServerConfig(host=args.host, port=args.port, data_dir=Path(args.data_dir), web_dist=web_dist,
                          workers=args.workers, max_queue=args.max_queue, job_time_limit_s=args.job_time_limit,
                          edit_token=token, models=models or None, depth=args.depth or "", runner=args.runner, ray=ray)
    try:
        config.validate()
    except ValueError as exc:
        print(f"strata: error: {exc}", file=sys.stderr)
        return 2
    app = create_app(config)
    # run_app calls `print` once the socket is bound, so this line never claims more than is true
    ready = f"strata: serving on http://{config.host}:{config.port}/ (data in {config.data_dir.resolve()})"
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    web.run_app(app, host=config.host, port=config.port, print=lambda _msg: print(ready, flush=True), access_log=None)
    return 0


def cmd_info(args: argparse.Namespace) -> int:
    data = Path(args.file).read_bytes()
    fmt = sniff_format(data, args.file)
    splats = decode_splats(data, args.file)
    info: dict = {"file": args.file, "format": fmt, "bytes": len(data), "count": splats.count,
                  "sh_degree": splats.sh_degree}
    if fmt == "spz":
        header = decode_spz(data)[1]
        info.update(version=header.version, fractional_bits=header.fractional_bits, flags=header.flags)
    if splats.count:
        info["aabb"] = {"min": splats.positions.min(0).tolist(), "max": splats.positions.max(0).tolist()}
    info["bytes_per_splat"] = len(data) / max(splats.count, 1)
    print(json.dumps(info, indent=None if args.json else 2))
    return 0


def cmd_convert(args: argparse.Namespace) -> int:
    from .bundle.atomic import write_bytes_atomic

    src = Path(args.input)
    splats = decode_splats(src.read_bytes(), src.name)
    fmt = Path(args.output).suffix.lstrip(".").lower()
    write_bytes_atomic(args.output, encode_splats(splats, fmt, SpzWriteOptions(version=args.spz_version)))
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    """The bundle's current revision as one file: glb keeps a node per layer / object / shadow, the others merge."""
    from .bundle.atomic import write_bytes_atomic
    from .bundle.gltf import export_bundle_glb
    from .bundle.manifest import read_manifest
    from .bundle.scene_bundle import MANIFEST, load_bundle_splats

    folder = Path(args.dir)
    if not (folder / MANIFEST).is_file():
        print(f"strata: error: {folder}: no scene.json (make a bundle with `strata generate`)", file=sys.stderr)
        return 2
    manifest = read_manifest(folder / MANIFEST)
    out = Path(args.out) if args.out else folder / f"{manifest['scene_id']}.{args.format}"
    if args.format == "glb":
        data = export_bundle_glb(folder, include_hidden=args.include_hidden)
    else:
        data = encode_splats(load_bundle_splats(folder, include_hidden=args.include_hidden)[1], args.format)
    write_bytes_atomic(out, data)
    print(f"strata: revision {manifest['revision']} -> {out} ({len(data):,} bytes)")
    return 0


def cmd_generate(args: argparse.Namespace) -> int:
    import json as _json

    import numpy as np
    from PIL import Image, UnidentifiedImageError

    from .bundle.atomic import write_bytes_atomic, write_png_atomic
    from .pipeline.build import BuildConfig, build_scene, scene_id_for
    from .pipeline.superres import SuperResConfig
    from .pipeline.capture import CaptureRefineConfig
    from .pipeline.keyframes import KeyframeConfig
    from .pipeline.fit import FitConfig
    from .pipeline.lift import LiftConfig
    from .pipeline.models_config import layered_config, panorama_fields
    from .pipeline.panorama import PanoramaConfig, generate_panorama, write_panorama

    try:
        models = _models(args)  # read once: the panorama and the layered stages take their sections
        depth = _depth_choice(args, models)  # before the panorama: a missing model fails in a second, not minutes
    except ValueError as exc:  # ModelError: the file, or the field, that is wrong
        print(f"strata: error: {exc}", file=sys.stderr)
        return 2
    out = Path(args.out)
    if (args.image is None) == (not args.prompt):
        print("strata: error: give --prompt TEXT or --image PANORAMA.png (one of them)", file=sys.stderr)
        return 2
    if args.image is not None:
        try:
            with Image.open(args.image) as im:
                rgb = np.asarray(im.convert("RGB"))
        except (OSError, UnidentifiedImageError) as exc:
            print(f"strata: error: --image: {exc}", file=sys.stderr)
            return 2
        from .ops.panorama_input import PanoramaInputError, normalise_panorama, panorama_size

        original = rgb
        try:
            w, h = panorama_size(original.shape[1], original.shape[0])  # refused before any work on the pixels
            if w < 64 or w > 8192:
                raise PanoramaInputError(f"an equirectangular panorama is 2:1 and 64..8192 wide; "
                                         f"this one is {original.shape[1]}x{original.shape[0]}")
            rgb, unknown, notes = normalise_panorama(original)
        except PanoramaInputError as exc:
            print(f"strata: error: --image: {exc}", file=sys.stderr)
            return 2
        for note in notes:
            print(f"strata: note: {note}")
        meta = {"prompt": args.prompt, "source": str(args.image), "width": w, "height": h, "backend": "image",
                "input_notes": notes}
        if rgb.shape != original.shape or unknown.any():  # keep what was given beside what is built from
            write_png_atomic(out / "panorama.original.png", original)
            meta["original_size"] = [int(original.shape[1]), int(original.shape[0])]
        write_png_atomic(out / "panorama.png", rgb)
        write_bytes_atomic(out / "panorama.json", (_json.dumps(meta, indent=1) + "\n").encode())
        print(f"strata: {w}x{h} panorama from {args.image}")
        settings = {"backend": "image", "width": w}
    else:
        try:
            config = PanoramaConfig(backend=args.backend, width=args.width, supersample=args.supersample,
                                    **panorama_fields(args.backend, models))
            result = generate_panorama(args.prompt, args.seed, config)
        except ValueError as exc:  # includes ModelError: the config field and the path that is missing
            print(f"strata: error: {exc}", file=sys.stderr)
            return 2
        write_panorama(out, result, config, args.prompt, args.seed)
        desc = result.description
        rgb = result.rgb
        if desc is None:
            stages = ", ".join(f"{k} {v.seconds:.1f} s" for k, v in result.diffusion.stages.items())
            print(f"strata: diffusion panorama {rgb.shape[1]}x{rgb.shape[0]} ({stages}; seam colour ratio "
                  f"{result.diffusion.seam['polar']['colour_ratio']:.2f}) -> {args.out}")
        else:
            print(f"strata: {desc.scene_type} scene, {len(desc.objects)} objects, {rgb.shape[1]}x{rgb.shape[0]} "
                  f"panorama in {result.seconds:.1f} s -> {args.out}")
            for note in desc.notes:
                print(f"strata: note: {note}")
        settings = {"backend": args.backend, "width": args.width, "seed": args.seed}
    if args.panorama_only:
        return 0
    try:
        given = {"iterations": args.fit_iterations, "view_size": args.fit_view_size}
        fit = FitConfig(enabled=args.fit and not args.no_fit, **{k: v for k, v in given.items() if v is not None})
        fit.validate()  # before the slow stages
        refine = CaptureRefineConfig() if args.refine is None else CaptureRefineConfig(iterations=args.refine)
        refine.validate()
        keyframes = KeyframeConfig() if args.keyframes is None else KeyframeConfig(count=args.keyframes)
        keyframes.validate()
        superres = SuperResConfig() if args.superres is None else SuperResConfig(method=args.superres)
        superres.validate()
        summary = build_scene(out, rgb, scene_id_for(out), args.prompt, settings,
                              BuildConfig(lift=LiftConfig() if args.detail is None else LiftConfig(detail=args.detail), fit=fit,
                                          refine=refine, keyframes=keyframes, superres=superres, layered=_with_depth(layered_config(models), depth)))
    except ValueError as exc:
        print(f"strata: error: {exc}", file=sys.stderr)
        return 2
    total = sum(summary["seconds"].values())
    print(f"strata: {summary['layers']} layers, {sum(summary['gaussians']):,} Gaussians "
          f"({', '.join(f'{g:,}' for g in summary['gaussians'])}) in {total:.1f} s -> {out / 'scene.json'}")
    return 0


def _depth_choice(args: argparse.Namespace, models: dict):
    """``--depth NAME`` as the depth stage's config (strata.pipeline.depth.depth_preset), checked now;
    None without the flag (the models file's depth model, else the default)."""
    if not args.depth:
        return None
    if "depth" in models:
        raise ValueError("--depth: the models file names a depth model too; give one of them")
    from .pipeline.depth import depth_preset

    return depth_preset(args.depth)


def _with_depth(layered, depth):
    from dataclasses import replace

    return layered if depth is None else replace(layered, depth=depth)


def _models(args: argparse.Namespace) -> dict:
    """The --models file's sections (read once here; {} without one)."""
    if not args.models:
        return {}
    from .backends.diffusion.models_file import read_models

    return read_models(args.models)


def cmd_layers(args: argparse.Namespace) -> int:
    """Scene folder with panorama.png -> layers/ (RGB-D per layer, masks, layers.json, contact sheet)."""
    import json as _json

    import numpy as np
    from PIL import Image

    from .pipeline.complete import CompleteConfig
    from .pipeline.depth import DepthConfig, DepthError
    from .pipeline.layered import LayeredConfig, Oracle, build_layered_panorama, write_layered
    from .pipeline.layers import LayerConfig
    from .pipeline.segment import SegmentConfig

    folder = Path(args.folder)
    image = folder / "panorama.png"
    if not image.is_file():
        print(f"error: {image} not found (make one with `strata generate`, or put a 2:1 panorama there)", file=sys.stderr)
        return 2
    with Image.open(image) as im:
        rgb = np.asarray(im.convert("RGB"))
    oracle_parts = {p for p in args.oracle.split(",") if p}
    unknown = oracle_parts - {"depth", "segment", "complete"}
    if unknown:
        print(f"error: --oracle: unknown stage(s) {', '.join(sorted(unknown))} (depth, segment, complete)", file=sys.stderr)
        return 2
    try:
        depth = _depth_choice(args, {})
    except ValueError as exc:  # DepthError / ModelError: the field and what to do
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if depth is not None and "depth" in oracle_parts:
        print("error: --depth and --oracle depth: give one of them", file=sys.stderr)
        return 2
    oracle = Oracle()
    if oracle_parts:
        from .eval.layered import oracle_for
        oracle = oracle_for(folder, oracle_parts)
    config = LayeredConfig(
        depth=depth or DepthConfig(backend="oracle" if "depth" in oracle_parts else "geometric"),
        segment=SegmentConfig(backend="oracle" if "segment" in oracle_parts else "superpixel"),
        layers=LayerConfig(max_layers=args.max_layers),
        complete=CompleteConfig(method="oracle" if "complete" in oracle_parts else args.method or CompleteConfig().method))
    try:
        layered = build_layered_panorama(rgb, config, oracle)
    except (DepthError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    out = write_layered(folder, layered, config)
    manifest = _json.loads((out / "layers.json").read_text())
    if args.json:
        print(_json.dumps({k: manifest[k] for k in ("count", "indoor", "choice", "seconds")}, indent=1))
    else:
        print(f"{layered.count} layers ({len(layered.segmentation.assets())} assets, "
              f"{'indoor' if layered.depth_result.indoor else 'outdoor'}) in {sum(layered.seconds.values()):.1f} s -> {out}")
        for layer in manifest["layers"]:
            print(f"  layer {layer['index']}: {len(layer['assets'])} assets, depth {layer['depth_range_m'][0]}..{layer['depth_range_m'][1]} m")
    return 0


def cmd_eval(args: argparse.Namespace) -> int:
    from .eval import EvalConfig, evaluate_folder
    from .eval.report import format_table

    folder = Path(args.dir)
    if not (folder / "ground_truth" / "scene_description.json").is_file() and not (folder / "scene.json").is_file():
        print(f"strata: error: {folder}: neither ground truth (ground_truth/) nor a bundle (scene.json) to score; "
              "make one with `strata generate`", file=sys.stderr)
        return 2
    config = EvalConfig(view_size=args.view_size, views_per_offset=args.views, baseline_width=args.baseline_width, seed=args.seed,
                        zoom=args.zoom)
    report = evaluate_folder(folder, config, sheet=not args.no_sheet)
    print(json.dumps(report) if args.json else format_table(report))
    return 0


def cmd_edit(args: argparse.Namespace) -> int:
    import math

    from .pipeline.compose import EditError, edit_folder, read_edit_log, active_edits, compose, BASE_MANIFEST
    from .bundle.manifest import read_manifest

    folder = Path(args.dir)
    chosen = [k for k in ("move", "rotate", "scale", "hide", "show") if getattr(args, k) is not None] + (["undo"] if args.undo else [])
    if len(chosen) != 1:
        print("strata: error: give exactly one of --move, --rotate, --scale, --hide, --show, --undo", file=sys.stderr)
        return 2
    try:
        raw = None
        if not args.undo:
            obj = getattr(args, chosen[0]) if chosen[0] in ("hide", "show") else getattr(args, chosen[0])[0]
            raw = {"object": obj}
            if chosen[0] in ("hide", "show"):
                raw["visible"] = chosen[0] == "show"
            else:
                base_path = folder / (BASE_MANIFEST if (folder / BASE_MANIFEST).is_file() else "scene.json")
                base = read_manifest(base_path)
                records = read_edit_log(folder)
                now = compose(base, active_edits(records), base["revision"] + len(records)).manifest
                entry = next((o for o in now["objects"] if o["id"] == obj), None)
                if entry is None:
                    raise EditError("object", f"no object '{obj[:60]}' in this scene")
                t = entry["transform"]
                try:
                    values = [float(v) for v in getattr(args, chosen[0])[1:]]
                except ValueError:
                    raise EditError(f"--{chosen[0]}", "values must be numbers") from None
                if not all(math.isfinite(v) for v in values):
                    raise EditError(f"--{chosen[0]}", "values must be finite numbers")
                if chosen[0] == "move":
                    raw["transform"] = {"translation": [a + b for a, b in zip(t["translation"], values)]}
                elif chosen[0] == "rotate":  # degrees about world +Y, after the current rotation
                    from scipy.spatial.transform import Rotation
                    q = (Rotation.from_euler("y", values[0], degrees=True) * Rotation.from_quat(t["rotation"])).as_quat()
                    raw["transform"] = {"rotation": [float(v) for v in q]}
                else:
                    raw["transform"] = {"scale": values[0]}
        composition, result = edit_folder(folder, raw)
    except EditError as exc:
        print(f"strata: error: {exc.field}: {exc}", file=sys.stderr)
        return 2
    out = {"revision": composition.manifest["revision"], "result": result.to_json() if result else "undone"}
    if args.json:
        print(json.dumps(out))
    else:
        print(f"strata: revision {out['revision']}" + (f": {result.id} at {result.transform['translation']}"
              + (f" ({result.clamped})" if result.clamped else "") if result and result.transform else ""))
    return 0


DEPTH_HELP = ("depth preset: geometric (default; the offline priors) | fastdepth (FastDepth ONNX, installed by "
              "`make setup`, on tangent views fused with the priors as the metric anchor)")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="strata", description="Strata: prompt / panorama -> layered 3D Gaussian scene")
    sub = parser.add_subparsers(dest="command", required=True)

    serve = sub.add_parser("serve", help="run the HTTP server and the viewer")
    serve.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1, loopback only)")
    serve.add_argument("--port", type=int, default=8000, help="TCP port (default 8000)")
    serve.add_argument("--data-dir", default="data", help="folder holding scenes/<id>/ bundles (default ./data)")
    serve.add_argument("--web-dist", default=str(_repo_root() / "web" / "dist"),
                       help="built viewer folder (default: web/dist of this checkout)")
    serve.add_argument("--no-viewer", action="store_true", help="serve the API and scene files only")
    serve.add_argument("--token", default=None, help="require 'Authorization: Bearer TOKEN' to edit / delete "
                       "(default: none on loopback, a random one printed at start otherwise)")
    serve.add_argument("--models", default=None, help="JSON file naming the local weights of the learned backends "
                       "(panorama: offers 'diffusion' to clients; depth, segment, complete: used by every job)")
    serve.add_argument("--depth", default=None, help="depth preset every job uses: " + DEPTH_HELP)
    serve.add_argument("--workers", type=int, default=1, help="generation jobs run at once, one process each (default 1)")
    serve.add_argument("--max-queue", type=int, default=8, help="queued jobs before new ones get 503 (default 8)")
    serve.add_argument("--job-time-limit", type=float, default=1800.0, help="seconds before a running job is stopped (default 1800)")
    serve.add_argument("--runner", choices=("local", "ray"), default="local",
                       help="how jobs run: local (one process per job, the default) or ray (each stage a Ray task)")
    serve.add_argument("--ray-address", default=None, help="with --runner ray: the cluster's head HOST:PORT to join "
                       "(default: start a local Ray instance on 127.0.0.1, dashboard and metrics off)")
    serve.add_argument("--ray-cpus", type=int, default=None, help="CPUs of the local Ray instance (default: all)")
    serve.add_argument("--ray-stage-cpus", type=float, default=1.0, help="CPUs each stage task asks Ray for (default 1)")
    serve.add_argument("--ray-cuda-gpus", type=float, default=1.0, help="GPUs a stage that needs CUDA asks for (default 1)")
    serve.add_argument("--ray-cuda-stages", default="", help="comma-separated stages that always ask for a GPU "
                       "(panorama, layered, scene; default: only those whose configured models run on CUDA)")
    serve.add_argument("--ray-gpu-resource", default="", help="a custom Ray resource CUDA stages also ask 1 of (e.g. A100)")
    serve.set_defaults(func=cmd_serve)

    gen = sub.add_parser("generate", help="prompt -> panorama (+ ground truth) in a scene folder")
    gen.add_argument("--backend", default="procedural", help="panorama backend: procedural (default, offline) | diffusion (LayerPano3D Stage I; needs --models)")
    gen.add_argument("--models", default=None, help="JSON file naming the local weights of the learned backends: panorama (with --backend diffusion), depth, segment, complete (see strata.backends.diffusion.models_file)")
    gen.add_argument("--depth", default=None, help=DEPTH_HELP)
    gen.add_argument("--prompt", default="", help="what to build, e.g. 'a cozy living room with a sofa and a lamp'")
    gen.add_argument("--image", default=None, help="your own equirectangular PNG / JPEG instead of a prompt (within 2 %% of 2:1 is "
                     "resampled to it; black unscanned poles and a flat nadir patch are filled)")
    gen.add_argument("--seed", type=int, default=0, help="layout seed, 0..2^32-1 (same prompt + seed = same scene)")
    gen.add_argument("--width", type=int, default=2048, help="panorama width in pixels, even, 64..4096 (height = width/2)")
    gen.add_argument("--supersample", type=int, default=2, help="anti-aliasing rays per pixel per axis, 1..4 (default 2)")
    gen.add_argument("--out", required=True, help="scene folder to write (created if missing)")
    gen.add_argument("--detail", type=float, default=None, help="merge smooth pixels into fewer, larger Gaussians: 0 = one per pixel, 3 = 2-20x fewer (default: LiftConfig's, 3)")
    gen.add_argument("--fit-iterations", type=int, default=None,
                     help="most fitting iterations per layer, one view each (default: strata.pipeline.fit.FitConfig's); 0 = no fitting")
    gen.add_argument("--fit-view-size", type=int, default=None,
                     help="side of the square views the Gaussians are fitted to, pixels (default: FitConfig's)")
    gen.add_argument("--fit", action="store_true", help="run the Gaussian fit (off by default: on the capture-point "
                     "check it costs 1-3 dB after the colour solve; a fit that lowers the check is undone anyway)")
    gen.add_argument("--no-fit", action="store_true", help="no Gaussian fit (the default; overrides --fit)")
    gen.add_argument("--refine", type=int, default=None, metavar="N",
                     help="capture refinement iterations: colours, opacities and sizes against the panorama, Gaussians kept "
                          "on their rays, on views 1.5x finer than the panorama (default: 300 with gsplat on a CUDA GPU, 3 on the "
                          "CPU up to 1024 px wide, where an iteration takes ~2.3 s, none wider, ~4x that at 2048; 0 = off)")
    gen.add_argument("--superres", default=None, choices=("off", "bicubic", "realesrgan", "realcugan"),
                     help="x2 super-resolution of the far layers (median depth >= 3 m) before the lift (default: off; "
                          "see the README's super-resolution table)")
    gen.add_argument("--keyframes", type=int, default=None, metavar="N",
                     help="keyframes along the walkable region whose disocclusions are inpainted and lifted into the layers "
                          "(default: 8 from 512 px panoramas, none below; 0 = off)")
    gen.add_argument("--panorama-only", action="store_true", help="stop after the panorama (no layers, no bundle)")
    gen.set_defaults(func=cmd_generate)

    lay = sub.add_parser("layers", help="panorama -> layered RGB-D panorama (depth, segmentation, layers, completion)")
    lay.add_argument("folder", help="scene folder holding panorama.png")
    lay.add_argument("--method", default=None, choices=["membrane", "migan", "fsr", "telea"],
                     help="hole filling: membrane (harmonic from the rim), migan (MI-GAN, installed by make setup), fsr, telea "
                          "(default: the complete stage's, see the README's completion table)")
    lay.add_argument("--depth", default=None, help=DEPTH_HELP)
    lay.add_argument("--max-layers", type=int, default=4, help="at most this many asset layers (N is chosen from the data)")
    lay.add_argument("--oracle", default="", help="ablation: comma list of stages fed the generator's ground truth (depth,segment,complete)")
    lay.add_argument("--json", action="store_true", help="print the layer choice and timings as JSON")
    lay.set_defaults(func=cmd_layers)
    ev = sub.add_parser("eval", help="score a scene folder against its procedural ground truth")
    ev.add_argument("dir", help="folder written by `strata generate` (a scene.json there is scored too)")
    ev.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    ev.add_argument("--view-size", type=int, default=192, help="side of the square evaluation views, pixels (default 192)")
    ev.add_argument("--views", type=int, default=4, help="views per off-centre distance (default 4)")
    ev.add_argument("--baseline-width", type=int, default=768, help="ERP width the baseline is lifted at (default 768)")
    ev.add_argument("--seed", type=int, default=0, help="camera placement seed (default 0)")
    ev.add_argument("--no-sheet", action="store_true", help="skip the contact sheet PNG (eval_contact_sheet.png)")
    ev.add_argument("--zoom", type=int, default=3, choices=range(9), metavar="N", help="also score the capture-point views magnified this many times, 1-8 (0: not; default 3)")
    ev.set_defaults(func=cmd_eval)

    ed = sub.add_parser("edit", help="move / rotate / scale / hide an object of a scene folder (a new revision; undo with --undo)")
    ed.add_argument("dir", help="scene folder holding scene.json (its edit log is edits.json there)")
    ed.add_argument("--move", nargs=4, metavar=("OBJ", "DX", "DY", "DZ"), help="move OBJ by DX DY DZ metres (then snapped onto the surface under it)")
    ed.add_argument("--rotate", nargs=2, metavar=("OBJ", "DEG"), help="turn OBJ by DEG degrees about the vertical")
    ed.add_argument("--scale", nargs=2, metavar=("OBJ", "S"), help="set OBJ's uniform scale to S (> 0)")
    ed.add_argument("--hide", metavar="OBJ", help="hide OBJ (and its shadow)")
    ed.add_argument("--show", metavar="OBJ", help="show OBJ again")
    ed.add_argument("--undo", action="store_true", help="take back the newest edit")
    ed.add_argument("--json", action="store_true", help="print the revision and the placed transform as JSON")
    ed.set_defaults(func=cmd_edit)

    exp = sub.add_parser("export", help="a scene folder's current revision as one .glb (KHR_gaussian_splatting), .ply, .splat or .spz")
    exp.add_argument("dir", help="scene folder (with scene.json)")
    exp.add_argument("--format", choices=("glb", "ply", "splat", "spz"), default="glb",
                     help="glb: a glTF node per layer, object and shadow; the others: one merged file (default glb)")
    exp.add_argument("--out", help="output file (default DIR/<scene_id>.<format>)")
    exp.add_argument("--include-hidden", action="store_true", help="also the hidden layers and objects")
    exp.set_defaults(func=cmd_export)

    bundle = sub.add_parser("bundle", help="inspect and convert splat files").add_subparsers(dest="bundle_cmd", required=True)
    info = bundle.add_parser("info", help="decode a .spz / .ply / .splat / .glb file and print its facts")
    info.add_argument("file", help="path of the splat file")
    info.add_argument("--json", action="store_true", help="one-line JSON")
    info.set_defaults(func=cmd_info)
    convert = bundle.add_parser("convert", help="convert between .spz, .ply, .splat and .glb (by extension)")
    convert.add_argument("input", help="source file (.spz v2-v4, .ply, .splat, .glb with KHR_gaussian_splatting)")
    convert.add_argument("output", help="destination file; its extension picks the format")
    convert.add_argument("--spz-version", type=int, default=3, choices=(2, 3, 4), help="SPZ version to write (default 3)")
    convert.set_defaults(func=cmd_convert)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except BundleFormatError as exc:
        print(f"strata: error: {exc}", file=sys.stderr)
        return 2
    except FileNotFoundError as exc:
        print(f"strata: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
