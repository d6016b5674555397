"""What miniowl never sees in training, to measure true zero-shot detection.

- ``HELDOUT_OBJECTS``: whole objects (never rendered for training);
- the paraphrase at ``HELDOUT_PARAPHRASE`` of every object (training uses the others);
- synonyms: colour words and nouns that occur in no catalog description (checked by a test), used
  as "crimson soda can" (colour synonym + a trained noun) or "blue basin" (trained colour + noun synonym);
- ``HELDOUT_GENERATOR_SEEDS``: procedural objects (``openmoo.catalog.procedural``) of these seeds.
"""

from __future__ import annotations

HELDOUT_OBJECTS = (
    "black_soda_can", "orange_water_bottle", "pink_dumbbell", "yellow_toy_car", "orange_chip_bag", "purple_jar",
    "white_eggplant", "blue_candle", "green_thermos", "yellow_bell_pepper", "pink_peach", "white_basket",
)
HELDOUT_PARAPHRASE = 2  # descriptions[2]

COLOUR_SYNONYMS = {
    "red": ("crimson", "scarlet"), "blue": ("navy", "azure"), "green": ("emerald",), "yellow": ("golden",),
    "purple": ("violet",), "pink": ("magenta",), "white": ("ivory",), "black": ("ebony",), "orange": ("tangerine",),
}
NOUN_SYNONYMS = {"bowl": "basin", "mug": "teacup", "soda_can": "cola tin", "tennis_ball": "racquet ball", "banana": "plantain"}


def synonym_queries(obj) -> list[str]:
    """Held-out phrasings of a catalog object (may be empty)."""
    out = []
    noun = obj.descriptions[0][len(obj.color) + 1 :] if obj.color and obj.descriptions[0].startswith(obj.color + " ") else None
    if noun:
        for syn in COLOUR_SYNONYMS.get(obj.color, ()):
            out.append(f"{syn} {noun}")
        if obj.category in NOUN_SYNONYMS:
            out.append(f"{obj.color} {NOUN_SYNONYMS[obj.category]}")
    return out


# Training-only phrasings (never the held-out words above): more ways to say a colour and more
# sentence shapes, so the text projection learns to read meaning rather than one template.
COLOUR_VARIANTS = {
    "red": ("bright red", "reddish", "cherry red", "ruby", "brick red"),
    "blue": ("bluish", "dark blue", "cobalt", "sapphire", "sky blue"),
    "green": ("greenish", "light green", "lime green", "olive green", "forest green"),
    "yellow": ("yellowish", "bright yellow", "lemon yellow", "mustard", "sunflower yellow"),
    "purple": ("purplish", "deep purple", "lavender", "plum", "lilac"),
    "pink": ("pinkish", "light pink", "rose pink", "fuchsia", "hot pink"),
    "white": ("whitish", "off-white", "snow white", "cream", "pearl white"),
    "black": ("blackish", "dark black", "jet black", "charcoal", "onyx"),
    "orange": ("orangey", "bright orange", "amber", "burnt orange", "pumpkin orange"),
    "brown": ("brownish", "dark brown", "tan", "chestnut", "coffee brown"),
    "gray": ("grey", "greyish", "slate gray", "ash gray"), "silver": ("metallic", "shiny silver", "chrome", "steel"),
}
TEMPLATES = ("the {c} {n}", "a {c} {n}", "{n} that is {c}", "{c} colored {n}", "{n} in {c}")


def training_phrasings(obj) -> list[str]:
    """Extra training descriptions of an object built from its trained description words."""
    if not obj.color or not obj.descriptions[0].startswith(obj.color + " "):
        return []
    nouns = [d[len(obj.color) + 1 :] for k, d in enumerate(obj.descriptions) if k != HELDOUT_PARAPHRASE and d.startswith(obj.color + " ")]
    colours = [obj.color, *COLOUR_VARIANTS.get(obj.color.split()[0], ())]
    return [t.format(c=c, n=n) for n in nouns for c in colours for t in TEMPLATES]

# Generator seeds of procedural objects (openmoo.catalog.procedural) that only the benchmark draws
# ("generated unseen objects"); the training side refuses them (detect.training.scenes). The
# benchmark's objects are also of held-out (kind, colour) combinations, a fifth of them, which
# training never generates, so no held-out name is a training name: colours and shapes are known,
# their combination is new.
HELDOUT_GENERATOR_SEEDS = (9_000_017,)
HELDOUT_COMBO_SHARE = 5  # one (kind, colour) combination in 5


def heldout_combo(kind: str, colour: str) -> bool:
    """Whether procedural objects of this kind ("block") and main colour ("teal") are held out."""
    import zlib

    return zlib.crc32(f"{kind}/{colour}".encode()) % HELDOUT_COMBO_SHARE == 0


def heldout_colour_words() -> set[str]:
    """The held-out colour words: generated objects (training's and the benchmark's) use none of them,
    so "generated unseen objects" measures new objects, not new words."""
    return {w for syns in COLOUR_SYNONYMS.values() for s in syns for w in s.split()}
