"""The check that an object's descriptions say nothing its object contradicts.

Evaluations and the detector's training query with these strings, so "white purple vegetable" (a
white eggplant) or "red red berry" teach and measure nonsense. A description passes when

- no content word or colour phrase appears twice ("blue plastic plastic bowl", "red red berry";
  "light green tube with a light pink band" is fine), and no two colours stand in a row ("light
  green green vegetable");
- every colour word names a colour of the object: its colour attribute or the colour of one of its
  parts as built (a white water bottle may be "white bottle with a blue cap": its cap is blue);
- the first colour word is the object's own colour attribute ("blue white water bottle" fails).

Colours compare by basic colour (``colours.families``): "navy soda can" fits a blue can, "teal"
fits blue and green. A colour word that ends the description is read as its noun ("orange",
"lime"). Used by the catalog tests over every object and by the generator of ``procedural.py``.

    description_problems(obj)   # obj.descriptions = ("white eggplant", "white purple vegetable"), a white eggplant
    # -> ["'white purple vegetable': two colours in a row, 'white' 'purple'",
    #     "'white purple vegetable': 'purple' is not a colour of the object (white; parts: green, white)"]
"""

from __future__ import annotations

from openmoo.catalog.colours import colour_terms, families, text_families, tokens

FUNCTION_WORDS = frozenset({"a", "an", "the", "of", "with", "and", "in", "on", "that", "is", "its", "to", "for", "by"})


def object_colours(obj) -> tuple[frozenset[str], frozenset[str]]:
    """(basic colours of the colour attribute, basic colours of every part as built)."""
    own = text_families(obj.color)
    parts = frozenset().union(*(families(g.color) for g in obj.shape.geoms))
    return own, parts


def text_problems(text: str, own: frozenset[str], parts: frozenset[str], label: str = "") -> list[str]:
    """What is wrong with one description of an object whose colour attribute names ``own`` and
    whose parts are coloured ``parts`` (basic colours); empty if nothing."""
    out = []
    label = label or f"{text!r}"
    toks = tokens(text)
    content = [t for t, _ in toks if t not in FUNCTION_WORDS]  # a colour phrase ("light blue") is one token
    repeated = sorted({w for w in content if content.count(w) > 1})
    if repeated:
        out.append(f"{label}: repeats {', '.join(map(repr, repeated))}")
    for (a, ca), (b, cb) in zip(toks, toks[1:]):
        if ca and cb:  # "light green green vegetable", "blue white water bottle": one object, one colour word before its noun
            out.append(f"{label}: two colours in a row, {a!r} {b!r}")
    terms = colour_terms(text)
    seen = []
    for t in terms:
        if t in seen:
            continue  # already reported as repeated
        seen.append(t)
        if not families(t) & (own | parts):
            out.append(f"{label}: {t!r} is not a colour of the object ({_show(own)}; parts: {_show(parts)})")
    if own and terms and not families(terms[0]) & own:
        out.append(f"{label}: its first colour {terms[0]!r} is not the object's colour ({_show(own)})")
    return out


def description_problems(obj) -> list[str]:
    """Every problem of every description of a catalog object (an ``ObjectSpec``); empty if none."""
    own, parts = object_colours(obj)
    return [p for d in obj.descriptions for p in text_problems(d, own, parts)]


def _show(fams: frozenset[str]) -> str:
    return ", ".join(sorted(fams)) or "none"
