"""The object catalog: which objects exist, how they look, which skills they take part in, and
the training/evaluation splits (the paper's Table 1).

The catalog is data: ``objects.yaml`` in this package (read it: one line per object), plus any
user catalog files, which add categories and objects in the same format. Every file is checked
against one schema (``schema.py``) before any object is built; a bad file raises CatalogError
naming the file, the entry, the field and what was expected::

    from openmoo.catalog import load_catalog
    cat = load_catalog(extra=["my_objects.yaml"])
    cat.split("unseen_category")          # -> list[ObjectSpec]
    cat.eligible("knock_over", "target", "seen")

Splits
------
``core``            training objects used in every skill they are eligible for (~16)
``diverse``         training objects used in pick only (~90)
``train``           core + diverse
``seen``            evaluation set drawn from the training objects (~49)
``unseen_object``   evaluation: new instances of training categories (~22)
``unseen_category`` evaluation: categories never seen in training (~25)
``open_world``      extra objects for the robustness evaluation
``generated``       procedural objects (``openmoo.catalog.procedural``), training only; the default
                    catalog holds none: ``moo collect --split generated --generated N`` adds them
"""

from __future__ import annotations

import difflib
import functools
import math
import os
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import yaml

from openmoo.catalog.schema import BASE_SPLITS, CATALOG_FORMAT, ROLES, SIZES, SKILLS, CatalogError, check_document
from openmoo.catalog.shapes import COLORS, Shape, build_shape

__all__ = ["BASE_SPLITS", "CATALOG_FORMAT", "EVAL_SPLITS", "ROLES", "SIZES", "SKILLS", "SPLITS", "Catalog", "CatalogError",
           "ObjectSpec", "check_choice", "load_catalog"]

SPLITS = ("train", "core", "diverse", "seen", "unseen_object", "unseen_category", "open_world", "generated")
EVAL_SPLITS = ("seen", "unseen_object", "unseen_category")
PACKAGE_FILE = "openmoo/catalog/objects.yaml"


@dataclass(frozen=True)
class ObjectSpec:
    """One catalog object. ``descriptions[0]`` is the detector prompt, the rest paraphrases."""

    id: str
    name: str
    category: str
    color: str
    size: str
    shape_word: str
    split: str
    eval_seen: bool
    descriptions: tuple[str, ...]
    builder: str
    params: dict = field(hash=False, compare=False)
    mass: float = 0.1
    friction: float = 1.5
    skills: dict = field(default_factory=dict, hash=False, compare=False)  # skill -> tuple of roles
    scale: float = 1.0
    source: str = ""

    @property
    def prompt(self) -> str:
        return self.descriptions[0]

    @property
    def splits(self) -> list[str]:
        out = [self.split]
        if self.split in ("core", "diverse"):
            out.insert(0, "train")
        if self.eval_seen:
            out.append("seen")
        return out

    def roles(self, skill: str) -> tuple[str, ...]:
        return tuple(self.skills.get(skill, ()))

    @functools.cached_property
    def shape(self) -> Shape:
        return build_shape(self.builder, self.params, self.scale)

    def to_json(self) -> dict:
        return {
            "id": self.id,
            "name": self.name,
            "category": self.category,
            "attributes": {"color": self.color, "size": self.size, "shape": self.shape_word},
            "descriptions": {"prompt": self.prompt, "paraphrases": list(self.descriptions[1:])},
            "splits": self.splits,
            "skills": {s: list(r) for s, r in self.skills.items()},
            "physics": {"mass_kg": self.mass, "friction": self.friction},
            "source": self.source,
        }


class Catalog:
    """All objects by id, with split and eligibility queries."""

    def __init__(self, objects: list[ObjectSpec], name: str = "openmoo-default", version: str = "1",
                 category_names: dict[str, tuple[str, ...]] | None = None):
        self.objects: dict[str, ObjectSpec] = {}
        for o in objects:
            if o.id in self.objects:
                raise CatalogError(f"duplicate object id {o.id!r} (in {o.source} and {self.objects[o.id].source})")
            self.objects[o.id] = o
        self.name = name
        self.version = version
        # category -> what it is called, its noun first, then its synonyms (as the catalog files give them)
        given = category_names or {}
        self.category_names: dict[str, tuple[str, ...]] = {c: given.get(c, (c.replace("_", " "),)) for c in self.categories}

    def __len__(self) -> int:
        return len(self.objects)

    def __iter__(self):
        return iter(self.objects.values())

    @property
    def categories(self) -> list[str]:
        return sorted({o.category for o in self})

    def get(self, key: str) -> ObjectSpec:
        """Look up by id or by name; unknown -> error with the closest names."""
        if key in self.objects:
            return self.objects[key]
        for o in self:
            if o.name == key:
                return o
        names = [o.name for o in self] + list(self.objects)
        close = difflib.get_close_matches(key, names, n=5, cutoff=0.4)
        hint = f"; closest: {', '.join(close)}" if close else ""
        raise CatalogError(f"unknown object {key!r}{hint} (see `moo catalog` for all {len(self)} objects)")

    def split(self, name: str) -> list[ObjectSpec]:
        check_choice("split", name, SPLITS)
        return [o for o in self if name in o.splits]

    def eligible(self, skill: str, role: str, split: str | None = None) -> list[ObjectSpec]:
        check_choice("skill", skill, SKILLS)
        check_choice("role", role, ROLES)
        pool = self.split(split) if split else list(self)
        return [o for o in pool if role in o.roles(skill)]

    def require_role(self, obj: ObjectSpec, skill: str, role: str) -> None:
        if role not in obj.roles(skill):
            valid = ", ".join(o.name for o in self.eligible(skill, role)[:12])
            raise CatalogError(
                f"{obj.name!r} cannot be the {role} of {skill} (it takes roles {obj.roles(skill) or 'none'} there); "
                f"eligible objects include: {valid}, ..."
            )


def check_choice(kind: str, value: str, choices) -> None:
    if value not in choices:
        raise CatalogError(f"unknown {kind} {value!r}; valid {kind}s: {', '.join(choices)}")


class _StrictLoader(yaml.SafeLoader):
    """PyYAML's safe loader, except that a key given twice in one mapping is an error (PyYAML keeps
    the last one and drops the first without a word)."""

    def construct_mapping(self, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            if isinstance(key_node, yaml.ScalarNode) and key_node.tag != "tag:yaml.org,2002:merge":
                if (key_node.tag, key_node.value) in seen:
                    raise yaml.constructor.ConstructorError(None, None, f"key {key_node.value!r} given twice", key_node.start_mark)
                seen.add((key_node.tag, key_node.value))
        return super().construct_mapping(node, deep)


def _read_yaml(text: str, source: str):
    try:
        return yaml.load(text, Loader=_StrictLoader)
    except yaml.MarkedYAMLError as e:
        at = f", line {e.problem_mark.line + 1}, column {e.problem_mark.column + 1}" if e.problem_mark else ""
        context = f" ({e.context} that starts at line {e.context_mark.line + 1}, column {e.context_mark.column + 1})" if e.context_mark else ""
        raise CatalogError(f"{source}{at}: not valid YAML: {e.problem}{context}") from None
    except (yaml.YAMLError, ValueError, RecursionError) as e:  # e.g. '!!int abc', a date like 2024-13-01, deep nesting
        raise CatalogError(f"{source}: not valid YAML: {e}") from None


def _parse_file(text: str, source: str, package_categories: dict, taken: dict) -> tuple[dict, list[ObjectSpec]]:
    """Check the whole file against the schema (openmoo/catalog/schema.py), then build its objects."""
    doc = _read_yaml(text, source)
    check_document(doc, source, package_categories, taken)
    scales = {"small": 0.85, "medium": 1.0, "large": 1.15} | (doc.get("size_scale") or {})
    cats = doc.get("categories") or {}
    objs = []
    for i, raw in enumerate(doc.get("objects") or []):
        cat = cats.get(raw["category"], package_categories.get(raw["category"]))
        size = raw.get("size", "medium")
        spec = ObjectSpec(
            id=raw["id"],
            name=raw["name"],
            category=raw["category"],
            color=raw.get("color", ""),
            size=size,
            shape_word=cat.get("shape", ""),
            split=raw["split"],
            eval_seen=raw.get("eval_seen", False),
            descriptions=tuple(raw["descriptions"]),
            builder=raw.get("builder", cat["builder"]),
            params=dict(cat.get("params") or {}) | dict(raw.get("look") or {}) | dict(raw.get("params") or {}),
            mass=float(raw.get("mass", cat.get("mass", 0.1))),
            friction=float(raw.get("friction", cat.get("friction", 1.5))),
            skills={s: tuple(r) for s, r in (raw.get("skills") or cat.get("skills") or {}).items()},
            scale=float(scales[size]),
            source=source,
        )
        _check_shape(spec, f"{source}: object #{i} ({spec.id})")
        objs.append(spec)
    return cats, objs


def _check_shape(spec: ObjectSpec, where: str) -> None:
    """Build the object's shape once: what the schema cannot see (a user builder's own checks, or
    parameters that are each fine but together give a part of size <= 0) fails here, not mid-episode."""
    try:
        shape = spec.shape  # cached on the spec, so the scene builder does not build it again
    except Exception as e:  # whatever the builder raises, the user needs the entry that caused it
        raise CatalogError(f"{where}: builder {spec.builder!r} failed with parameters {spec.params}: {e}") from e
    for g in shape.geoms:
        if not all(math.isfinite(s) and s > 0 for s in g.size) or not (isinstance(g.color, str) and g.color in COLORS):
            raise CatalogError(f"{where}: builder {spec.builder!r} with parameters {spec.params} gives a {g.type} of size "
                               f"{tuple(round(s, 4) for s in g.size)} coloured {g.color!r}; sizes must be positive and "
                               "colours named: check the parameters")


@functools.lru_cache(maxsize=1)
def _package() -> tuple[dict, tuple[ObjectSpec, ...]]:
    text = resources.files("openmoo.catalog").joinpath("objects.yaml").read_text()
    cats, objs = _parse_file(text, PACKAGE_FILE, {}, {})
    return cats, tuple(objs)


def _read_file(path: str) -> str:
    p = Path(path)
    if not p.is_file():
        raise CatalogError(f"catalog file not found: {path}" if not p.exists() else f"{path}: not a file (a catalog file is YAML)")
    try:
        return p.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise CatalogError(f"{path}: not a UTF-8 text file (a catalog file is YAML)") from None


def _names(cats: dict) -> dict[str, tuple[str, ...]]:
    """A file's categories -> their names: the noun (the key, underscores as spaces, without one),
    then the synonyms, lower case, single spaces, each once."""
    return {k: tuple(dict.fromkeys(" ".join(n.lower().split()) for n in [c.get("noun", k.replace("_", " ")), *c.get("synonyms", ())]))
            for k, c in cats.items()}


@functools.lru_cache(maxsize=8)
def _load(extra: tuple[tuple[str, int], ...]) -> Catalog:
    package_categories, objs = _package()
    objs = list(objs)
    taken = {}  # id or name -> (object id, file): a user object may not take a name that picks another
    for o in objs:
        taken[o.id] = taken[o.name] = (o.id, o.source)
    names = ["openmoo-default"]
    category_names = _names(package_categories)
    for path, _ in extra:
        cats, more = _parse_file(_read_file(path), path, package_categories, taken)
        objs += more
        names.append(Path(path).stem)
        category_names = _names(cats) | category_names  # a package category keeps its own names
    return Catalog(objs, name="+".join(names), category_names=category_names)


def _modified(path: str) -> int:
    try:
        return os.stat(path).st_mtime_ns
    except OSError:
        return -1


def load_catalog(extra: list[str] | tuple[str, ...] = ()) -> Catalog:
    """The package catalog plus any user catalog files (same format; may use package categories).

    Every file is checked against the schema in ``openmoo/catalog/schema.py`` first: a bad file
    raises CatalogError naming the file, the entry, the field and what was expected. A file edited
    since the last call is read again."""
    return _load(tuple((str(e), _modified(str(e))) for e in extra))
