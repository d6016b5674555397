"""Contact sheet of catalog objects: each rendered alone, close up, with its name, so a person can
check that every object looks like what it is called."""

from __future__ import annotations

import mujoco
import numpy as np
from PIL import Image, ImageDraw, ImageFont
from tqdm import tqdm

from openmoo.catalog import ObjectSpec
from openmoo.sim.render import FrameRenderer
from openmoo.sim.scene import PlacedObject, build_mjcf
from openmoo.sim.variants import get_variant

SPLIT_COLOURS = {
    "core": (30, 120, 30),
    "diverse": (60, 60, 60),
    "unseen_object": (20, 60, 170),
    "unseen_category": (170, 40, 20),
    "open_world": (120, 40, 140),
}


def render_object(spec: ObjectSpec, size: int = 128) -> np.ndarray:
    quat = np.array([np.cos(0.3), 0.0, 0.0, np.sin(0.3)])
    xml = build_mjcf([PlacedObject(spec, np.array([0.0, 0.0, -spec.shape.lo[2]]), quat)], get_variant("default"),
                     np.array([0.4, 0.3, 0.4]), np.array([1.0, 0, 0, 0]), size)
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    cam = mujoco.MjvCamera()
    extent = float(np.max(spec.shape.hi - spec.shape.lo))
    cam.lookat[:] = [0.0, 0.0, (spec.shape.hi[2] - spec.shape.lo[2]) / 2]
    cam.distance = 0.12 + 1.9 * extent
    cam.azimuth, cam.elevation = 90.0, -35.0
    with FrameRenderer(model, size) as r:
        return r.rgb(data, cam)


def contact_sheet(objects: list[ObjectSpec], path: str, tile: int = 112, cols: int = 12) -> str:
    rows = (len(objects) + cols - 1) // cols
    label_h = 26
    sheet = Image.new("RGB", (cols * tile, rows * (tile + label_h)), (255, 255, 255))
    draw = ImageDraw.Draw(sheet)
    font = ImageFont.load_default()
    for k, spec in enumerate(tqdm(objects, desc="rendering objects", unit="obj")):
        x, y = (k % cols) * tile, (k // cols) * (tile + label_h)
        sheet.paste(Image.fromarray(render_object(spec, tile)), (x, y))
        words, line1, line2 = spec.name.split(), "", ""
        for w in words:  # wrap the name onto two lines
            if len(line1) + len(w) < 19 and not line2:
                line1 = f"{line1} {w}".strip()
            else:
                line2 = f"{line2} {w}".strip()
        colour = SPLIT_COLOURS.get(spec.split, (0, 0, 0))
        draw.text((x + 2, y + tile + 1), line1, fill=colour, font=font)
        draw.text((x + 2, y + tile + 13), line2, fill=colour, font=font)
    sheet.save(path)
    return path
