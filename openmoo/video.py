"""Writing frames as MP4 (imageio-ffmpeg) or GIF (Pillow), with captions drawn in."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont


def upscale(frame: np.ndarray, scale: int) -> Image.Image:
    """The frame as an image, enlarged ``scale`` times with nearest-neighbour pixels."""
    im = Image.fromarray(frame)
    return im if scale == 1 else im.resize((im.width * scale, im.height * scale), Image.NEAREST)


def caption(frame: np.ndarray, lines: list[str], scale: int = 1) -> np.ndarray:
    """Draw text lines on a dark band at the top of an RGB frame."""
    im = upscale(frame, scale)
    draw = ImageDraw.Draw(im)
    font = ImageFont.load_default()
    h = 12 * len(lines) + 4
    draw.rectangle([0, 0, im.width, h], fill=(0, 0, 0))
    for k, line in enumerate(lines):
        draw.text((3, 2 + 12 * k), line, fill=(255, 255, 255), font=font)
    return np.asarray(im)


BOX_COLOURS = [(255, 40, 40), (40, 120, 255), (40, 200, 80), (230, 180, 30)]


def draw_detections(frame: np.ndarray, boxes: list, labels: list[str], scale: int = 1, scores: list | None = None) -> np.ndarray:
    """Boxes (x0, y0, x1, y1 in the frame's pixels; None = not found) with their labels, and the
    mask's dots at the box centres (white, outlined in the box colour: 1.0 first object, 0.5 second)."""
    im = upscale(frame, scale)
    draw = ImageDraw.Draw(im)
    for k, (box, label) in enumerate(zip(boxes, labels)):
        c = BOX_COLOURS[k % len(BOX_COLOURS)]
        if box is None:
            draw.text((3, im.height - 12 * (len(boxes) - k)), f"{label}: not found", fill=c)
            continue
        x0, y0, x1, y1 = (v * scale for v in box)
        draw.rectangle([x0, y0, x1, y1], outline=c, width=2)
        cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
        r = 3 if k == 0 else 2
        draw.ellipse([cx - r, cy - r, cx + r, cy + r], fill=(255, 255, 255), outline=c)
        text = label if scores is None or scores[k] is None else f"{label} {scores[k]:.2f}"
        draw.text((x0 + 2, max(0, y0 - 11)), text, fill=c)
    return np.asarray(im)


def draw_dots(frame: np.ndarray, points: list, radius: int = 3) -> np.ndarray:
    """Mark the mask's dots (x, y in the frame's pixels; None skipped) with small rings: what the
    policy was told, drawn on every frame of a rollout video."""
    im = Image.fromarray(frame)
    draw = ImageDraw.Draw(im)
    for k, pt in enumerate(points):
        if pt is None:
            continue
        x, y = pt
        c = BOX_COLOURS[k % len(BOX_COLOURS)]
        draw.ellipse([x - radius, y - radius, x + radius, y + radius], outline=c, width=2)
    return np.asarray(im)


def box_centres(boxes: list | None, scale: float = 1.0) -> list:
    """The mask's dot positions (box centres, see :func:`openmoo.mask.box_centre`) scaled to a video frame."""
    from openmoo.mask import box_centre

    return [None if b is None else tuple(v * scale for v in box_centre(b)) for b in (boxes or [])]


def write_video(path: str | Path, frames: list[np.ndarray], fps: int = 10) -> Path:
    """Write frames (H, W, 3 uint8) to .mp4 or .gif, chosen by the file extension."""
    path = Path(path)
    if not frames:
        raise ValueError("no frames to write")
    path.parent.mkdir(parents=True, exist_ok=True)
    suffix = path.suffix.lower()
    if suffix == ".gif":
        ims = [Image.fromarray(f) for f in frames]
        ims[0].save(path, save_all=True, append_images=ims[1:], duration=int(1000 / fps), loop=0)
    elif suffix == ".mp4":
        import imageio.v2 as imageio

        h, w = frames[0].shape[:2]
        pad = lambda f: np.pad(f, ((0, (-h) % 16), (0, (-w) % 16), (0, 0)))  # noqa: E731 (codec wants /16)
        with imageio.get_writer(path, fps=fps, codec="libx264", quality=7, macro_block_size=1) as wr:
            for f in frames:
                wr.append_data(pad(f))
    else:
        raise ValueError(f"unknown video format {suffix!r}: use .mp4 or .gif")
    return path


def save_png(path: str | Path, frame: np.ndarray) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(frame).save(path)
    return path
