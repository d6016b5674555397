"""The user's nouns -> the catalog's categories, applied after parsing, where the catalog is known.

    from openmoo.catalog import load_catalog
    from openmoo.catalog_nouns import understand_in_catalog
    r = understand_in_catalog("grab the yellow duck on the left", load_catalog())
    r.understood.objects, r.nouns     # ('yellow rubber duck',), (('yellow duck', 'yellow rubber duck'),)
    print(r)                          # understood: pick yellow rubber duck (the one on the left) (...)  [yellow duck -> ...]

    python -m openmoo.catalog_nouns "take the teddy on the right"                 # the reading, with the map
    python -m openmoo.catalog_nouns --bench tests/data/spatial_heldout2.tsv      # freeform's bench, nouns mapped

:func:`openmoo.freeform.understand` knows no catalog and keeps objects as said ("duck"); the
detector was trained on the catalog's descriptions ("yellow rubber duck") and finds worse boxes for
the user's word. :class:`CatalogNouns` replaces an object description (and a reference's anchors)
by the category it names when it names exactly one; everything else stays as said:

- A description that is an object's id or name, or contains a category's noun (its last word for a
  one-word noun: "orange" in "orange can" is a colour), is left alone.
- Else the longest run of its last words that is a variant (``VARIANTS``: British / US and
  colloquial words, written here from general English, e.g. aubergine -> eggplant, trash can -> bin)
  is replaced by the standard word first; a variant whose target names no category leaves the
  description as said (no further rule: "trash can" never becomes a soda can).
- Then the longest run of its last words that is one of a category's names (its ``noun`` or a
  ``synonyms`` entry in the catalog file: "toy duck", "tv remote"), if that names one category;
  else its last word, the head noun, against every category it can name: the head of a category's
  name ("can" in "soda can" and in "can of soda", "duck" in "toy duck"), a one-word synonym
  ("soda", "doughnut"), or the first word of a multi-word noun ("teddy" of "teddy bear"). It is
  replaced only when exactly one category matches ("can" -> soda can; "ball", "bottle", "soap"
  match several and stay as said).
- The words before the replaced ones (colour, size, material) are kept unless the category noun
  already holds them: "yellow duck" -> "yellow rubber duck", "chocolate candy bar" -> "chocolate bar".

A template instruction ("pick red soda can") is never changed: whoever typed it chose its words.
Every replacement is listed (``nouns``) and printed after the "understood:" line, so the map is
never silent.
"""

from __future__ import annotations

import argparse
import functools
import sys
from dataclasses import dataclass, replace
from openmoo.catalog import Catalog, load_catalog
from openmoo.freeform import Understood, benchmark, format_bench, print_readings, understand
from openmoo.instruction import Instruction, InstructionError, make

# Regional and colloquial words for things a catalog may hold, as said -> the standard word. Written
# from general English, not from any phrasings file; an entry acts only where its target is one of
# the catalog's categories (or names exactly one of them, as "can" names the soda can).
VARIANTS: dict[str, str] = {
    "aubergine": "eggplant", "brinjal": "eggplant", "courgette": "zucchini", "capsicum": "bell pepper",
    "torch": "flashlight", "doughnut": "donut", "fairy cake": "cupcake", "tin": "can", "fizzy drink": "soda",
    "trash can": "bin", "garbage can": "bin", "dustbin": "bin", "clicker": "remote control", "zapper": "remote control",
    "ducky": "duck", "duckie": "duck", "biscuit": "cookie", "crisp packet": "chip bag",
}
# Words after which a name's head has been said ("can of soda", "ball for tennis", "vegetable with a green stem").
_HEAD_ENDS = ("of", "with", "for")


def _head(name: str) -> str:
    words = name.split()
    cut = next((i for i, w in enumerate(words) if w in _HEAD_ENDS and i > 0), len(words))
    return words[cut - 1]


class CatalogNouns:
    """The map of one catalog: :meth:`description` for one object description, :meth:`apply` for a reading."""

    def __init__(self, catalog: Catalog):
        names = catalog.category_names
        self.nouns = {cat: ns[0] for cat, ns in names.items()}
        self._exact = {o.id for o in catalog} | {o.name.lower() for o in catalog}
        self._phrases: dict[str, set[str]] = {}  # a category's name -> the categories it names
        self._heads: dict[str, set[str]] = {}  # a word -> the categories it can name as a head noun
        for cat, ns in names.items():
            for n in ns:
                self._phrases.setdefault(n, set()).add(cat)
                self._heads.setdefault(_head(n), set()).add(cat)
            if len(ns[0].split()) > 1:  # "teddy" of "teddy bear"
                self._heads.setdefault(ns[0].split()[0], set()).add(cat)

    def description(self, said: str) -> str:
        """The description with its noun replaced by the one category it names; as said otherwise."""
        words = said.lower().split()
        if not words or said.lower() in self._exact or self._has_category(words):
            return said
        for k in range(len(words), 0, -1):
            variant = VARIANTS.get(" ".join(words[-k:]))
            if variant is not None:
                words = words[:-k] + variant.split()
                if self._has_category(words):
                    return self._keep_attributes(words[:-len(variant.split())], variant)
                return self._noun_of(words) or said
        return self._noun_of(words) or said

    def _has_category(self, words: list[str]) -> bool:
        text = f" {' '.join(words)} "
        return any(f" {n} " in text for n in self.nouns.values() if " " in n) or words[-1] in self.nouns.values()

    def _noun_of(self, words: list[str]) -> str | None:
        k, cats = 1, self._heads.get(words[-1], set())
        for n in range(len(words), 1, -1):  # "toy duck", "tv remote": a name the catalog gives, longest first
            if " ".join(words[-n:]) in self._phrases:
                k, cats = n, self._phrases[" ".join(words[-n:])]
                break
        if len(cats) != 1:  # no category, or several ("ball": tennis ball, rubber ball): as said
            return None
        return self._keep_attributes(words[:-k], self.nouns[next(iter(cats))])

    @staticmethod
    def _keep_attributes(before: list[str], noun: str) -> str:
        return " ".join([w for w in before if w not in noun.split()] + [noun])

    def apply(self, u: Understood) -> NounReading:
        """The reading with every object and anchor description mapped; a template instruction, or a
        map that would make the two objects one ("move the can near the soda can"), as read."""
        if not u.verb_phrase:  # a template instruction (freeform gives those an empty verb phrase)
            return NounReading(u, u)
        objects = tuple(self.description(o) for o in u.objects)
        refs = tuple(None if r is None else replace(r, anchors=tuple(map(self.description, r.anchors))) for r in u.references)
        if objects == u.objects and refs == u.references:
            return NounReading(u, u)
        try:
            if len(objects) == 2 and objects[0] == objects[1] and all(refs):  # "the soda can on the left ... the other soda can"
                ins = Instruction(u.skill, u.instruction.verb, objects)
            else:
                ins = make(u.skill, *objects)
        except InstructionError:
            return NounReading(u, u)
        return NounReading(replace(u, instruction=ins, references=refs), u)


@dataclass(frozen=True)
class NounReading:
    """A reading with the catalog's nouns (``understood``) and as the parser gave it (``said``)."""

    understood: Understood
    said: Understood

    @property
    def nouns(self) -> tuple[tuple[str, str], ...]:
        """(as said, as mapped) for each description the map changed, objects first, then anchors."""
        pairs = list(zip(self.said.objects, self.understood.objects))
        for a, b in zip(self.said.references, self.understood.references):
            if a is not None:
                pairs += zip(a.anchors, b.anchors)
        return tuple(dict.fromkeys((s, m) for s, m in pairs if s != m))

    @property
    def changes(self) -> str:
        """The map, for the 'understood:' line: 'yellow duck -> yellow rubber duck, aubergine -> eggplant'."""
        return ", ".join(f"{s} -> {m}" for s, m in self.nouns)

    def __str__(self) -> str:
        return f"{self.understood}  [{self.changes}]" if self.nouns else str(self.understood)


def understand_in_catalog(text: str, catalog: Catalog | None = None) -> NounReading:
    """:func:`openmoo.freeform.understand`, then :meth:`CatalogNouns.apply` with ``catalog`` (the
    package's by default); raises what ``understand`` raises."""
    return nouns_of(catalog if catalog is not None else load_catalog()).apply(understand(text))


@functools.lru_cache(maxsize=8)
def nouns_of(catalog: Catalog) -> CatalogNouns:
    """The map of ``catalog``, built once per catalog object (load_catalog returns the same one for the same files)."""
    return CatalogNouns(catalog)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m openmoo.catalog_nouns", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("text", nargs="*", help="instructions to read, one per argument")
    p.add_argument("--bench", metavar="TSV", help="score a phrasings file as `python -m openmoo.freeform --bench` does, "
                                                  "with the catalog's nouns")
    p.add_argument("--catalog", action="append", default=[], metavar="YAML", help="a user catalog file (repeatable)")
    args = p.parse_args(argv)
    catalog = load_catalog(tuple(args.catalog))
    if args.bench:
        mapped = []

        def read(text, threshold, margin):
            r = nouns_of(catalog).apply(understand(text, threshold, margin))
            mapped.extend(r.nouns)
            return r.understood

        print(format_bench(benchmark(args.bench, read=read), args.bench) + f"\n  (catalog nouns, {len(mapped)} description(s) "
              "mapped: " + ", ".join(f"{s!r} -> {m!r}" for s, m in dict.fromkeys(mapped)) + ")")
    return print_readings(args.text, lambda t: understand_in_catalog(t, catalog))


if __name__ == "__main__":
    sys.exit(main())
