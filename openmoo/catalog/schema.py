"""The catalog file format as one schema, and the check every catalog file passes before anything
is built from it (the package's ``objects.yaml`` and user files alike).

A file is a mapping with the fields of :data:`FILE_FIELDS`. ``categories`` maps a category name to
a mapping with the fields of :data:`CATEGORY_FIELDS`; ``objects`` is a list of mappings with the
fields of :data:`OBJECT_FIELDS`. Builder parameters (a category's ``params``, an object's ``look`` and
``params``) are checked against the builder's own signature in ``shapes.py``: the builder must take
the parameter, a number must be positive, a colour must be one of ``COLORS``.

A failed check raises :class:`CatalogError` naming the file, the entry, the field, what was expected
and what was found, e.g.::

    mine.yaml: object #0 (red_toy_rocket): field 'descriptions': expected a list of at least 3
    non-empty strings (the detector prompt, then 2 or more paraphrases), got the string 'red rocket'
"""

from __future__ import annotations

import difflib
import inspect
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from openmoo.catalog.shapes import BUILDERS, CATALOG_COLORS, COLORS, LENGTH_PARAMS
from openmoo.instruction import TEMPLATES

CATALOG_FORMAT = 1
SKILLS = tuple(TEMPLATES)  # the skill names are the instruction templates' (openmoo.instruction)
ROLES = ("target", "reference", "container")
BASE_SPLITS = ("core", "diverse", "unseen_object", "unseen_category", "open_world")
SIZES = ("small", "medium", "large")
# Builder parameters that take a word, not a colour name or a number (None: leave the part out).
WORD_PARAMS: dict[tuple[str, str], tuple] = {("rod", "end"): (None, "leaves", "cap", "head"), ("box", "grasp_along"): ("x", "y")}
MAX_COUNT = 100  # segments, studs, stripes: a part count, bounded so a typo cannot stall the scene builder


class CatalogError(ValueError):
    pass


# A check returns None when the value is fine, else what was expected ("a positive number").
Check = Callable[[Any], "str | None"]


@dataclass(frozen=True)
class Field:
    check: Check
    required: bool = False


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def text(v) -> str | None:
    return None if isinstance(v, str) and v.strip() else "a non-empty string"


def positive(v) -> str | None:
    return None if _is_number(v) and v > 0 else "a positive number"


def flag(v) -> str | None:
    return None if isinstance(v, bool) else "true or false"


def one_of(choices) -> Check:
    return lambda v: None if isinstance(v, str) and v in choices else f"one of {', '.join(choices)}"


def texts(at_least: int = 0, why: str = "") -> Check:
    def check(v):
        ok = isinstance(v, list) and len(v) >= at_least and all(text(s) is None for s in v)
        return None if ok else f"a list of at least {at_least} non-empty strings{why}"

    return check


def mapping(v) -> str | None:
    return None if isinstance(v, dict) and all(isinstance(k, str) for k in v) else "a mapping with names as keys"


def builder_name(v) -> str | None:
    return None if isinstance(v, str) and v in BUILDERS else f"a registered builder: {', '.join(sorted(BUILDERS))}"


def skills(v) -> str | None:
    expected = f"a mapping of skill ({', '.join(SKILLS)}) to a list of roles ({', '.join(ROLES)}), e.g. {{pick: [target]}}"
    if not isinstance(v, dict):
        return expected
    for skill, roles in v.items():
        if skill not in SKILLS:
            return f"{expected}; {skill!r} is not a skill"
        if not isinstance(roles, list) or not all(isinstance(r, str) and r in ROLES for r in roles):
            return f"{expected}; the roles of {skill} are {_show(roles)}"
    return None


def size_scale(v) -> str | None:
    expected = f"a mapping of size ({', '.join(SIZES)}) to a positive number"
    if not isinstance(v, dict):
        return expected
    bad = [k for k, s in v.items() if k not in SIZES or positive(s)]
    return f"{expected}; bad entry {bad[0]!r}" if bad else None


def catalog_format(v) -> str | None:
    return None if type(v) is int and v == CATALOG_FORMAT else f"the number {CATALOG_FORMAT}"


FILE_FIELDS: dict[str, Field] = {
    "format": Field(catalog_format, required=True),
    "name": Field(text),
    "size_scale": Field(size_scale),
    "categories": Field(mapping),
    "objects": Field(lambda v: None if isinstance(v, list) else "a list of objects (one '- {id: ..., name: ...}' per object)"),
}
CATEGORY_FIELDS: dict[str, Field] = {
    "noun": Field(text),
    "synonyms": Field(texts()),
    "builder": Field(builder_name, required=True),
    "params": Field(mapping),
    "mass": Field(positive),
    "friction": Field(positive),
    "shape": Field(text),
    "skills": Field(skills),
}
OBJECT_FIELDS: dict[str, Field] = {
    "id": Field(text, required=True),
    "name": Field(text, required=True),
    "category": Field(text, required=True),
    "split": Field(one_of(BASE_SPLITS), required=True),
    "descriptions": Field(texts(3, " (the detector prompt, then 2 or more paraphrases)"), required=True),
    "color": Field(text),
    "size": Field(one_of(SIZES)),
    "eval_seen": Field(flag),
    "builder": Field(builder_name),
    "look": Field(mapping),
    "params": Field(mapping),
    "mass": Field(positive),
    "friction": Field(positive),
    "skills": Field(skills),
}


def param_problem(builder: str, key: str, value) -> str | None:
    """What ``builder`` expects for its parameter ``key`` (read from its default), or None if ``value`` is fine."""
    sig = inspect.signature(BUILDERS[builder]).parameters
    default = sig[key].default if key in sig else inspect.Parameter.empty
    colour = (f"a colour name ({', '.join(CATALOG_COLORS)}, or another of the {len(COLORS) - len(CATALOG_COLORS)} names of the "
              "measured palette, openmoo/catalog/colours.py: teal, navy, coral, ...)")
    if (builder, key) in WORD_PARAMS:
        words = WORD_PARAMS[builder, key]
        ok, expected = value in words, "one of " + ", ".join("null" if w is None else w for w in words)
    elif isinstance(default, bool):
        ok, expected = isinstance(value, bool), "true or false"
    elif isinstance(default, int):
        low = 0 if default == 0 else 1
        ok, expected = type(value) is int and low <= value <= MAX_COUNT, f"an integer from {low} to {MAX_COUNT}"
    elif isinstance(default, float):
        ok, expected = positive(value) is None, "a positive number" + (" (a length in metres)" if key in LENGTH_PARAMS else "")
    elif isinstance(default, tuple):
        ok = isinstance(value, list) and len(value) == len(default) and all(type(n) is int and 0 < n <= MAX_COUNT for n in value)
        expected = f"a list of {len(default)} integers from 1 to {MAX_COUNT}"
    elif isinstance(default, str) or default is None:
        ok, expected = value is None or _is_colour(value), f"{colour} or null (leave that part out)"
    else:  # no default (a user's builder): a number or a colour
        ok, expected = positive(value) is None or _is_colour(value), f"a positive number or {colour}"
    return None if ok else expected


def _is_colour(v) -> bool:
    return isinstance(v, str) and v in COLORS


def _show(v) -> str:
    if v is None:
        return "null (nothing)"
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, str):
        return f"the string {_short(repr(v))}"
    if isinstance(v, (int, float)):
        return f"the number {v!r}"
    kind = {list: "a list", dict: "a mapping"}.get(type(v), f"a {type(v).__name__}")
    return f"{kind} {_short(repr(v))}"


def _short(s: str, n: int = 80) -> str:
    return s if len(s) <= n else s[: n - 3] + "..."


def _check_fields(raw, fields: dict[str, Field], where: str, what: str) -> None:
    if not isinstance(raw, dict):
        raise CatalogError(f"{where}: expected {what} (a mapping with the fields {', '.join(fields)}), got {_show(raw)}")
    for key in raw:
        if key not in fields:
            close = difflib.get_close_matches(str(key), list(fields), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise CatalogError(f"{where}: unknown field {key!r}{hint}; the fields of {what} are {', '.join(fields)}")
    missing = [k for k, f in fields.items() if f.required and k not in raw]
    if missing:
        raise CatalogError(f"{where}: missing field(s) {', '.join(map(repr, missing))}; required in {what}: "
                           + ", ".join(k for k, f in fields.items() if f.required))
    for key, value in raw.items():
        expected = fields[key].check(value)
        if expected:
            raise CatalogError(f"{where}: field {key!r}: expected {expected}, got {_show(value)}")


def _check_params(builder: str, params: dict, where: str, field_name: str) -> None:
    sig = inspect.signature(BUILDERS[builder]).parameters
    for key, value in params.items():
        if key not in sig and not any(p.kind is p.VAR_KEYWORD for p in sig.values()):
            close = difflib.get_close_matches(key, list(sig), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise CatalogError(f"{where}: field {field_name!r}: builder {builder!r} takes no parameter {key!r}{hint}; "
                               f"its parameters are {', '.join(sig)}")
        expected = param_problem(builder, key, value)
        if expected:
            raise CatalogError(f"{where}: field {field_name!r}: parameter {key!r} of builder {builder!r}: "
                               f"expected {expected}, got {_show(value)}")


def check_document(doc, source: str, package_categories: dict, taken: dict[str, tuple[str, str]]) -> None:
    """Check a parsed catalog file against the schema; raise CatalogError at the first problem.

    ``package_categories``: the package's categories, which a user file may use but not redefine.
    ``taken``: id or name -> (object id, file) of every object loaded so far; this file's objects
    are added to it, as a name or id that already picks another object would pick the wrong one."""
    if isinstance(doc, dict) and "format" in doc and catalog_format(doc["format"]):
        raise CatalogError(f"{source}: catalog format {doc['format']!r}, expected {CATALOG_FORMAT} ('format: 1' at the top)")
    _check_fields(doc, FILE_FIELDS, source, "a catalog file")
    categories = doc.get("categories") or {}
    for name, cat in categories.items():
        where = f"{source}: category {name!r}"
        if name in package_categories:
            raise CatalogError(f"{where}: the package catalog already defines this category; use it by name "
                               "(leave it out of 'categories') or give yours a new name")
        _check_fields(cat, CATEGORY_FIELDS, where, "a category")
        _check_params(cat["builder"], cat.get("params") or {}, where, "params")
    for i, raw in enumerate(doc.get("objects") or []):
        label = raw.get("id") if isinstance(raw, dict) and isinstance(raw.get("id"), str) else "?"
        where = f"{source}: object #{i} ({label})"
        _check_fields(raw, OBJECT_FIELDS, where, "an object")
        cat = categories.get(raw["category"], package_categories.get(raw["category"]))
        if cat is None:
            close = difflib.get_close_matches(raw["category"], list(categories) + list(package_categories), n=3)
            hint = f" (closest: {', '.join(close)})" if close else ""
            raise CatalogError(f"{where}: field 'category': unknown category {raw['category']!r}{hint}; "
                               "define it under 'categories' in this file or use one of the package's (`moo catalog`)")
        builder = raw.get("builder", cat["builder"])
        _check_params(builder, cat.get("params") or {}, where, f"params of category {raw['category']!r}")
        for field_name in ("look", "params"):
            _check_params(builder, raw.get(field_name) or {}, where, field_name)
        for field_name in ("id", "name"):
            key = raw[field_name]
            if key in taken:
                other, other_source = taken[key]
                raise CatalogError(f"{where}: field {field_name!r}: {key!r} is already the id or name of object {other!r} in "
                                   f"{other_source}; an id or a name picks one object (`moo run`, Catalog.get), so choose another {field_name}")
        taken[raw["id"]] = taken[raw["name"]] = (raw["id"], source)
