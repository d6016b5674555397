"""The object catalog: which objects exist, how they look, which skills they take part in, and
the training/evaluation splits (the paper's Table 1).

The catalog is data: ``objects.yaml`` in this package (read it: one line per object), plus any
user catalog files, which add categories and objects in the same format::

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
"""

from __future__ import annotations

import difflib
import functools
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import yaml

from openmoo.catalog.shapes import BUILDERS, COLORS, Shape, build_shape
from openmoo.instruction import TEMPLATES

CATALOG_FORMAT = 1
SKILLS = tuple(TEMPLATES)  # the skill names are the instruction templates' (openmoo.instruction)
ROLES = ("target", "reference", "container")
BASE_SPLITS = ("core", "diverse", "unseen_object", "unseen_category", "open_world")
SPLITS = ("train", "core", "diverse", "seen", "unseen_object", "unseen_category", "open_world")
EVAL_SPLITS = ("seen", "unseen_object", "unseen_category")
SIZES = ("small", "medium", "large")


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


class CatalogError(ValueError):
    pass


class Catalog:
    """All objects by id, with split and eligibility queries."""

    def __init__(self, objects: list[ObjectSpec], name: str = "openmoo-default", version: str = "1"):
        self.objects: dict[str, ObjectSpec] = {}
        for o in objects:
            if o.id in self.objects:
                raise CatalogError(f"duplicate object id {o.id!r} (in {o.source} and {self.objects[o.id].source})")
            self.objects[o.id] = o
        self.name = name
        self.version = version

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


def _parse_file(text: str, source: str) -> tuple[dict, list[ObjectSpec]]:
    doc = yaml.safe_load(text) or {}
    if doc.get("format") != CATALOG_FORMAT:
        raise CatalogError(f"{source}: catalog format {doc.get('format')!r}, expected {CATALOG_FORMAT}")
    scales = {"small": 0.85, "medium": 1.0, "large": 1.15} | (doc.get("size_scale") or {})
    cats = doc.get("categories") or {}
    objs = []
    for i, raw in enumerate(doc.get("objects") or []):
        where = f"{source}: object #{i} ({raw.get('id', '?')})"
        missing = [k for k in ("id", "name", "category", "split", "descriptions") if k not in raw]
        if missing:
            raise CatalogError(f"{where}: missing fields {missing}")
        cat = cats.get(raw["category"]) or _DEFAULT_CATEGORIES.get(raw["category"])
        if cat is None:
            raise CatalogError(f"{where}: unknown category {raw['category']!r}")
        check_choice("split", raw["split"], BASE_SPLITS)
        size = raw.get("size", "medium")
        check_choice("size", size, SIZES)
        if len(raw["descriptions"]) < 3:
            raise CatalogError(f"{where}: needs a prompt and at least 2 paraphrases in 'descriptions'")
        builder = raw.get("builder", cat["builder"])
        if builder not in BUILDERS:
            raise CatalogError(f"{where}: unknown builder {builder!r}")
        params = dict(cat.get("params") or {}) | dict(raw.get("look") or {}) | dict(raw.get("params") or {})
        for k, v in params.items():
            if isinstance(v, str) and k not in ("end", "grasp_along") and v not in COLORS:
                raise CatalogError(f"{where}: unknown colour {v!r} for {k!r}")
        skills = {s: tuple(r) for s, r in (raw.get("skills") or cat.get("skills") or {}).items()}
        for s, roles in skills.items():
            check_choice("skill", s, SKILLS)
            for r in roles:
                check_choice("role", r, ROLES)
        objs.append(
            ObjectSpec(
                id=raw["id"],
                name=raw["name"],
                category=raw["category"],
                color=raw.get("color", ""),
                size=size,
                shape_word=cat.get("shape", ""),
                split=raw["split"],
                eval_seen=bool(raw.get("eval_seen", False)),
                descriptions=tuple(raw["descriptions"]),
                builder=builder,
                params=params,
                mass=float(raw.get("mass", cat.get("mass", 0.1))),
                friction=float(raw.get("friction", cat.get("friction", 1.5))),
                skills=skills,
                scale=float(scales[size]),
                source=source,
            )
        )
    return cats, objs


_DEFAULT_CATEGORIES: dict = {}


@functools.lru_cache(maxsize=8)
def _load(extra: tuple[str, ...]) -> Catalog:
    text = resources.files("openmoo.catalog").joinpath("objects.yaml").read_text()
    cats, objs = _parse_file(text, "openmoo/catalog/objects.yaml")
    _DEFAULT_CATEGORIES.update(cats)
    names = ["openmoo-default"]
    for path in extra:
        p = Path(path)
        if not p.exists():
            raise CatalogError(f"catalog file not found: {path}")
        _, more = _parse_file(p.read_text(), str(p))
        objs += more
        names.append(p.stem)
    return Catalog(objs, name="+".join(names))


def load_catalog(extra: list[str] | tuple[str, ...] = ()) -> Catalog:
    """The package catalog plus any user catalog files (same format; may reuse package categories)."""
    return _load(tuple(str(e) for e in extra))
