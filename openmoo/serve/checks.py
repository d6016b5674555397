"""What `moo serve` accepts from a request, checked before anything runs: a bad value is an HTTP
400 (413 for a body or file too large) with a message that names the field and the fix, never a
traceback. Nothing here touches the file system: uploads are parsed in memory, and a file name a
browser sends is only ever quoted in a message.

    seed = check_seed(fields.get("seed", "0"))
    fields, files = parse_form(request.headers["content-type"], body)
    ext = check_image("image1", files["image1"])
"""

from __future__ import annotations

import argparse
import io
from dataclasses import dataclass

from openmoo.argtypes import non_negative_int, pixel_point

MAX_UPLOAD_BYTES = 2 * 1024 * 1024  # an exemplar image (PNG or JPEG)
MIN_SIDE, MAX_SIDE = 8, 1024  # pixels, each side of an exemplar
MAX_FIELD_BYTES = 16 * 1024  # a text field of a form
MAX_PARTS = 16
MAX_BODY_BYTES = 2 * MAX_UPLOAD_BYTES + 64 * 1024  # two exemplars and the fields
MAX_JSON_BYTES = 64 * 1024
# content type -> (magic bytes, Pillow's format name, file suffix)
IMAGE_TYPES = {"image/png": (b"\x89PNG\r\n\x1a\n", "PNG", ".png"), "image/jpeg": (b"\xff\xd8\xff", "JPEG", ".jpg")}


class RequestError(ValueError):
    """A request the app refuses: the HTTP status and a message for the page."""

    def __init__(self, message: str, status: int = 400):
        super().__init__(message)
        self.status = status


@dataclass(frozen=True)
class Upload:
    filename: str  # as the browser sent it: for messages only
    content_type: str
    data: bytes


def _mb(n: int) -> str:
    return f"{n / 1024 / 1024:.1f} MB"


def check_seed(value) -> int:
    """A non-negative integer (the simulator's seeds), from a form field, a query or JSON."""
    if isinstance(value, bool) or not isinstance(value, (int, str)):
        raise RequestError(f"seed: expected a non-negative integer (0, 1, 2, ...), got {value!r}")
    try:
        return non_negative_int(str(value).strip())
    except argparse.ArgumentTypeError as e:
        raise RequestError(f"seed: {e}") from None


def check_choice(field: str, value, valid) -> str:
    if not isinstance(value, str) or value not in valid:
        raise RequestError(f"{field}: unknown {field} {value!r}; valid: {', '.join(valid)}")
    return value


def check_text(field: str, value, example: str) -> str:
    if not isinstance(value, str) or not value.strip():
        raise RequestError(f"{field}: empty; give one such as {example!r}")
    if len(value) > 500:
        raise RequestError(f"{field}: {len(value)} characters; at most 500")
    return value.strip()


def check_clicks(text: str, count: int, image_size: int) -> list[tuple[float, float]]:
    """``"x1,y1;x2,y2"``: one pixel of the policy's first frame per instruction object, in order,
    inside the ``image_size`` x ``image_size`` frame."""
    points = [p for p in (text or "").split(";") if p.strip()]
    if len(points) != count:
        raise RequestError(f"clicks: the instruction names {count} object(s); click once on each, in order (got {len(points)})")
    out = []
    for p in points:
        try:
            x, y = pixel_point(p.strip())
        except argparse.ArgumentTypeError as e:
            raise RequestError(f"clicks: {e}") from None
        if not (x < image_size and y < image_size):
            raise RequestError(f"clicks: {x:g},{y:g} is outside the {image_size} x {image_size} first frame: x and y are pixels "
                               f"from its top-left corner, 0 to {image_size - 1}")
        out.append((x, y))
    return out


def check_image(field: str, upload: Upload) -> str:
    """A PNG or JPEG exemplar: declared type, magic bytes and Pillow's reading agree, at most
    MAX_UPLOAD_BYTES, MIN_SIDE to MAX_SIDE pixels a side, decodes whole. Returns its suffix."""
    from PIL import Image, UnidentifiedImageError

    name = repr(upload.filename[:60])
    if not upload.data:
        raise RequestError(f"{field} ({name}): the file is empty; upload a PNG or JPEG crop of the object")
    if len(upload.data) > MAX_UPLOAD_BYTES:
        raise RequestError(f"{field} ({name}) is {_mb(len(upload.data))}; an exemplar may be at most {_mb(MAX_UPLOAD_BYTES)} "
                           "(crop it to the object)", 413)
    kind = IMAGE_TYPES.get(upload.content_type.split(";")[0].strip().lower())
    if kind is None:
        raise RequestError(f"{field} ({name}) has content type {upload.content_type!r}; upload a PNG or JPEG (image/png, image/jpeg)")
    magic, fmt, suffix = kind
    if not upload.data.startswith(magic):
        raise RequestError(f"{field} ({name}) is sent as {upload.content_type} but its bytes are not a {fmt} file; upload a real PNG or JPEG")
    try:
        with Image.open(io.BytesIO(upload.data)) as im:
            if im.format != fmt:
                raise RequestError(f"{field} ({name}) reads as {im.format}, not {fmt}; upload a PNG or JPEG")
            w, h = im.size
            if not (MIN_SIDE <= w <= MAX_SIDE and MIN_SIDE <= h <= MAX_SIDE):
                raise RequestError(f"{field} ({name}) is {w} x {h} pixels; an exemplar has sides of {MIN_SIDE} to {MAX_SIDE} pixels "
                                   "(crop or resize it)")
            im.load()  # the sides are checked first: no decompression bomb is decoded
    except (UnidentifiedImageError, OSError, SyntaxError, ValueError) as e:
        if isinstance(e, RequestError):
            raise
        raise RequestError(f"{field} ({name}) could not be decoded as {fmt} ({type(e).__name__}: {e}); upload an intact PNG or JPEG") from None
    return suffix


def _urlencoded(body: bytes) -> dict[str, str]:
    from urllib.parse import parse_qsl

    try:
        pairs = parse_qsl(body.decode("utf-8"), keep_blank_values=True, strict_parsing=False, max_num_fields=MAX_PARTS)
    except (UnicodeDecodeError, ValueError) as e:
        raise RequestError(f"the form could not be read ({e})") from None
    fields = dict(pairs)
    for name, value in fields.items():
        if len(value.encode()) > MAX_FIELD_BYTES:
            raise RequestError(f"field {name!r} is {len(value.encode())} bytes; at most {MAX_FIELD_BYTES}", 413)
    return fields


def parse_form(content_type: str | None, body: bytes) -> tuple[dict[str, str], dict[str, Upload]]:
    """A multipart/form-data body, parsed in memory: text fields and file parts by field name."""
    try:
        from python_multipart.multipart import MultipartParser, parse_options_header
    except ImportError:  # python-multipart before 0.0.13
        from multipart.multipart import MultipartParser, parse_options_header

    ctype, params = parse_options_header(content_type or "")
    if ctype == b"application/x-www-form-urlencoded":  # a form without files (curl -d)
        return _urlencoded(body), {}
    boundary = params.get(b"boundary")
    if ctype != b"multipart/form-data" or not boundary:
        raise RequestError("the run request must be a form: multipart/form-data (a browser FormData; needed for image files) "
                           "or application/x-www-form-urlencoded")
    parts: list[dict] = []
    cur: dict = {}

    def part_begin():
        cur.clear()
        cur.update(headers={}, field=b"", value=b"", data=bytearray())
        if len(parts) >= MAX_PARTS:
            raise RequestError(f"the form has more than {MAX_PARTS} parts")

    def header_field(data, start, end):
        cur["field"] += data[start:end]

    def header_value(data, start, end):
        cur["value"] += data[start:end]

    def header_end():
        cur["headers"][cur["field"].decode("latin-1").lower()] = cur["value"].decode("latin-1")
        cur["field"], cur["value"] = b"", b""

    def part_data(data, start, end):
        cur["data"] += data[start:end]
        if len(cur["data"]) > MAX_UPLOAD_BYTES:
            raise RequestError(f"a form part is over {_mb(MAX_UPLOAD_BYTES)}; an exemplar may be at most {_mb(MAX_UPLOAD_BYTES)}", 413)

    def part_end():
        parts.append({"headers": dict(cur["headers"]), "data": bytes(cur["data"])})

    parser = MultipartParser(boundary, {"on_part_begin": part_begin, "on_header_field": header_field, "on_header_value": header_value,
                                        "on_header_end": header_end, "on_part_data": part_data, "on_part_end": part_end})
    try:
        parser.write(body)
        parser.finalize()
    except RequestError:
        raise
    except ValueError as e:  # python-multipart's MultipartParseError (a FormParserError, a ValueError)
        raise RequestError(f"the form could not be read ({type(e).__name__}: {e})") from None
    fields: dict[str, str] = {}
    files: dict[str, Upload] = {}
    for p in parts:
        _, disp = parse_options_header(p["headers"].get("content-disposition", ""))
        name = disp.get(b"name", b"").decode("utf-8", "replace")
        if not name:
            raise RequestError("a form part has no field name")
        if b"filename" in disp:
            if p["data"] or disp[b"filename"]:  # an empty file input sends filename="" and no bytes: no file chosen
                files[name] = Upload(disp[b"filename"].decode("utf-8", "replace"), p["headers"].get("content-type", ""), p["data"])
            continue
        if len(p["data"]) > MAX_FIELD_BYTES:
            raise RequestError(f"field {name!r} is {len(p['data'])} bytes; at most {MAX_FIELD_BYTES}", 413)
        try:
            fields[name] = p["data"].decode("utf-8")
        except UnicodeDecodeError:
            raise RequestError(f"field {name!r} is not UTF-8 text") from None
    return fields, files
