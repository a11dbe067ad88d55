"""Human-readable output of the harness: a contact sheet PNG (ground truth | render | error) and a text table."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from ..bundle.atomic import write_bytes_atomic


def error_map(gt: np.ndarray, out: np.ndarray) -> np.ndarray:  # [H, W, 3] uint8 x2 -> heat map uint8
    err = np.abs(gt.astype(np.float64) - out.astype(np.float64)).mean(axis=2) / 255.0
    e = np.clip(err * 4.0, 0, 1)  # x4: a 25 % error is already full red
    return (np.stack([e, np.clip(1.5 - np.abs(e * 3 - 1.5), 0, 1) * 0.8, 1 - e], -1) * 255 * (e[..., None] > 0.01)).astype(np.uint8)


def contact_sheet(path: Path, views, sheets: dict[str, list[tuple[np.ndarray, np.ndarray]]]) -> None:
    names = list(sheets)
    size = sheets[names[0]][0][0].shape[0]
    label_h = 14
    cols = 1 + 2 * len(names)
    canvas = Image.new("RGB", (cols * size, len(views) * (size + label_h) + label_h), (20, 22, 26))
    draw = ImageDraw.Draw(canvas)
    headers = ["ground truth"] + [f"{n}{suffix}" for n in names for suffix in ("", " error")]
    for c, text in enumerate(headers):
        draw.text((c * size + 4, 1), text, fill=(230, 230, 230))
    for r, view in enumerate(views):
        y = label_h + r * (size + label_h)
        draw.text((4, y + 1), f"{view.group} m" if view.group != "centre" else "centre", fill=(170, 180, 190))
        gt = sheets[names[0]][r][0]
        canvas.paste(Image.fromarray(gt), (0, y + label_h))
        for k, name in enumerate(names):
            out = sheets[name][r][1]
            canvas.paste(Image.fromarray(out), ((1 + 2 * k) * size, y + label_h))
            canvas.paste(Image.fromarray(error_map(gt, out)), ((2 + 2 * k) * size, y + label_h))
    from io import BytesIO

    buf = BytesIO()
    canvas.save(buf, format="PNG")
    write_bytes_atomic(path, buf.getvalue())


def format_table(report: dict) -> str:
    lines = [f"{report['prompt']!r} ({report['scene_type']}), {report['seconds']} s"]
    lines.append(f"{'subject':10s} {'views':10s} {'PSNR':>7s} {'SSIM':>7s} {'holes':>8s} {'AbsRel':>8s}")
    for name in ("bundle", "baseline"):
        if name not in report:
            continue
        sub = report[name]
        if "centre" not in sub:
            continue
        rows = [("centre", sub["centre"])] + [(f"{k} m", v) for k, v in sub["offcentre"].items()]
        for label, m in rows:
            if m is None:
                continue
            rel = "-" if m["depth_absrel"] is None else f"{m['depth_absrel']:.4f}"
            psnr = "-" if m["psnr"] is None else f"{m['psnr']:.2f}"
            lines.append(f"{name:10s} {label:10s} {psnr:>7s} {m['ssim']:7.4f} {m['hole_fraction']:8.4f} {rel:>8s}")
    if report.get("input"):
        m = report["input"]
        lpips = "-" if m.get("lpips") is None else f"{m['lpips']:.4f}"
        lines.append(f"input fidelity (capture point vs panorama.png, {m['views']} views of {m['size']} px): PSNR {m['psnr']:.2f} dB "
                     f"mean, {m['psnr_min']:.2f} worst, SSIM {m['ssim']:.4f}, LPIPS {lpips}, holes {m['holes']:.4f}, "
                     f"{m['gaussians_per_pixel']:.3f} Gaussians per pixel")
        z = m.get("zoom")
        if z:
            zl = "-" if z.get("lpips") is None else f"{z['lpips']:.4f}"
            lines.append(f"  magnified {z['zoom']}x ({z['size']} px views): PSNR {z['psnr']:.2f} dB mean, {z['psnr_min']:.2f} worst, "
                         f"SSIM {z['ssim']:.4f}, LPIPS {zl}")
    walk = report.get("walkable")
    if walk:
        holes = ", ".join(f"{k} m {v:.4f}" if v is not None else f"{k} m -" for k, v in walk["offcentre_holes"].items())
        lines.append(f"walkable region: {walk['area_m2']:.2f} m^2; holes off-centre inside it ({walk['positions']} positions x 4 yaws): {holes}")
        if walk.get("note"):
            lines.append(walk["note"])
    nr = report.get("no_reference")
    if nr:
        parts = [f"{name} NIQE {m['niqe']:.2f} BRISQUE {m['brisque']:.1f}" for name, m in
                 (("panorama", nr.get("panorama")), ("views", nr.get("views")), ("panorama's views", nr.get("reference_views"))) if m]
        lines.append("no-reference (lower is better): " + ("; ".join(parts) if parts else "-") + (f" ({nr['note']})" if nr.get("note") else ""))
    if "note" in report:
        lines.append(report["note"])
    return "\n".join(lines)
