"""Colour words: a palette of named colours with measured RGB values, and which basic colour each
colour word or phrase names, so a description's colour words can be checked against its object.

``PALETTE`` maps a colour name (words joined by ``_``, as ``shapes.COLORS`` and catalog files spell
them) to its sRGB value as measured by the xkcd colour survey (R. Munroe, 2010: 222,500 sessions of
people naming random RGB samples; the survey's names and values are public domain, CC0, and
matplotlib ships them as ``XKCD_COLORS``, from where these were copied) and to the basic colours
(Berlin and Kay's eleven, plus silver, gold and clear) it belongs to. A name that is also a
catalog colour keeps the catalog's value in ``shapes.COLORS`` (the shipped detector was trained on
those renders); the others are new colours for generated objects and user catalogs.

    colour_terms("teal box with white stripes")   # -> ["teal", "white"]
    families("teal")                              # -> {"blue", "green"}
"""

from __future__ import annotations

import functools
import re

BASIC = ("red", "orange", "yellow", "green", "blue", "purple", "pink", "brown", "black", "white", "gray", "silver", "gold", "clear")

# name -> (sRGB hex from the xkcd colour survey, the basic colours it counts as)
PALETTE: dict[str, tuple[str, tuple[str, ...]]] = {
    "red": ("#e50000", ("red",)),
    "dark_red": ("#840000", ("red",)),
    "maroon": ("#650021", ("red", "brown")),
    "crimson": ("#8c000f", ("red",)),
    "scarlet": ("#be0119", ("red",)),
    "cherry_red": ("#f7022a", ("red",)),
    "burgundy": ("#610023", ("red", "purple")),
    "raspberry": ("#b00149", ("red", "pink")),
    "ruby": ("#ca0147", ("red",)),
    "vermillion": ("#f4320c", ("red", "orange")),
    "salmon": ("#ff796c", ("pink", "orange")),
    "coral": ("#fc5a50", ("pink", "orange", "red")),
    "rose": ("#cf6275", ("pink", "red")),
    "blush": ("#f29e8e", ("pink",)),
    "orange": ("#f97306", ("orange",)),
    "burnt_orange": ("#c04e01", ("orange", "brown")),
    "dark_orange": ("#c65102", ("orange",)),
    "light_orange": ("#fdaa48", ("orange",)),
    "tangerine": ("#ff9408", ("orange",)),
    "apricot": ("#ffb16d", ("orange",)),
    "amber": ("#feb308", ("orange", "yellow")),
    "rust": ("#a83c09", ("orange", "brown", "red")),
    "terracotta": ("#ca6641", ("orange", "brown", "red")),
    "copper": ("#b66325", ("orange", "brown")),
    "yellow": ("#ffff14", ("yellow",)),
    "lemon_yellow": ("#fdff38", ("yellow",)),
    "canary_yellow": ("#fffe40", ("yellow",)),
    "sunflower_yellow": ("#ffda03", ("yellow",)),
    "mustard": ("#ceb301", ("yellow", "brown")),
    "ochre": ("#bf9005", ("yellow", "brown", "orange")),
    "gold": ("#dbb40c", ("yellow", "gold")),
    "golden": ("#f5bf03", ("yellow", "gold")),
    "pale_yellow": ("#ffff84", ("yellow",)),
    "cream": ("#ffffc2", ("white", "yellow")),
    "beige": ("#e6daa6", ("brown", "white")),
    "khaki": ("#aaa662", ("brown", "green")),
    "sand": ("#e2ca76", ("brown", "yellow")),
    "tan": ("#d1b26f", ("brown",)),
    "light_brown": ("#ad8150", ("brown",)),
    "brown": ("#653700", ("brown",)),
    "dark_brown": ("#341c02", ("brown",)),
    "chestnut": ("#742802", ("brown", "red")),
    "caramel": ("#af6f09", ("brown", "orange")),
    "sienna": ("#a9561e", ("brown", "orange")),
    "taupe": ("#b9a281", ("brown", "gray")),
    "olive": ("#6e750e", ("green",)),
    "olive_green": ("#677a04", ("green",)),
    "lime": ("#aaff32", ("green", "yellow")),
    "lime_green": ("#89fe05", ("green",)),
    "chartreuse": ("#c1f80a", ("green", "yellow")),
    "light_green": ("#96f97b", ("green",)),
    "green": ("#15b01a", ("green",)),
    "kelly_green": ("#02ab2e", ("green",)),
    "grass_green": ("#3f9b0b", ("green",)),
    "emerald": ("#01a049", ("green",)),
    "forest_green": ("#06470c", ("green",)),
    "dark_green": ("#033500", ("green",)),
    "moss_green": ("#658b38", ("green",)),
    "sage": ("#87ae73", ("green", "gray")),
    "mint": ("#9ffeb0", ("green",)),
    "mint_green": ("#8fff9f", ("green",)),
    "jade": ("#1fa774", ("green",)),
    "teal": ("#029386", ("blue", "green")),
    "turquoise": ("#06c2ac", ("blue", "green")),
    "aqua": ("#13eac9", ("blue", "green")),
    "aquamarine": ("#04d8b2", ("blue", "green")),
    "cyan": ("#00ffff", ("blue", "green")),
    "sky_blue": ("#75bbfd", ("blue",)),
    "light_blue": ("#95d0fc", ("blue",)),
    "baby_blue": ("#a2cffe", ("blue",)),
    "powder_blue": ("#b1d1fc", ("blue",)),
    "cerulean": ("#0485d1", ("blue",)),
    "azure": ("#069af3", ("blue",)),
    "blue": ("#0343df", ("blue",)),
    "bright_blue": ("#0165fc", ("blue",)),
    "royal_blue": ("#0504aa", ("blue",)),
    "cobalt": ("#1e488f", ("blue",)),
    "sapphire": ("#2138ab", ("blue",)),
    "denim": ("#3b638c", ("blue",)),
    "steel_blue": ("#5a7d9a", ("blue", "gray")),
    "dark_blue": ("#00035b", ("blue",)),
    "navy": ("#01153e", ("blue",)),
    "navy_blue": ("#001146", ("blue",)),
    "indigo": ("#380282", ("blue", "purple")),
    "periwinkle": ("#8e82fe", ("blue", "purple")),
    "lavender": ("#c79fef", ("purple",)),
    "lilac": ("#cea2fd", ("purple",)),
    "light_purple": ("#bf77f6", ("purple",)),
    "violet": ("#9a0eea", ("purple",)),
    "purple": ("#7e1e9c", ("purple",)),
    "plum": ("#580f41", ("purple",)),
    "grape": ("#6c3461", ("purple",)),
    "dark_purple": ("#35063e", ("purple",)),
    "mauve": ("#ae7181", ("purple", "pink")),
    "orchid": ("#c875c4", ("purple", "pink")),
    "magenta": ("#c20078", ("pink", "purple")),
    "fuchsia": ("#ed0dd9", ("pink", "purple")),
    "hot_pink": ("#ff028d", ("pink",)),
    "pink": ("#ff81c0", ("pink",)),
    "light_pink": ("#ffd1df", ("pink",)),
    "baby_pink": ("#ffb7ce", ("pink",)),
    "bubblegum_pink": ("#fe83cc", ("pink",)),
    "black": ("#000000", ("black",)),
    "charcoal": ("#343837", ("black", "gray")),
    "dark_gray": ("#363737", ("gray", "black")),
    "gray": ("#929591", ("gray",)),
    "light_gray": ("#d8dcd6", ("gray",)),
    "slate": ("#516572", ("gray", "blue")),
    "gunmetal": ("#536267", ("gray",)),
    "silver": ("#c5c9c7", ("gray", "silver")),
    "white": ("#ffffff", ("white",)),
    "off_white": ("#ffffe4", ("white",)),
    "ivory": ("#ffffcb", ("white",)),
    "eggshell": ("#ffffd4", ("white",)),
}

# Colour words that are not palette names: other spellings, -ish forms, the shades of the
# detector's training phrasings (openmoo.detect.heldout) and words for see-through objects.
OTHER_TERMS: dict[str, tuple[str, ...]] = {
    "grey": ("gray",), "greyish": ("gray",), "grayish": ("gray",), "reddish": ("red",), "bluish": ("blue",),
    "greenish": ("green",), "yellowish": ("yellow",), "purplish": ("purple",), "pinkish": ("pink",), "whitish": ("white",),
    "blackish": ("black",), "orangey": ("orange",), "orangish": ("orange",), "brownish": ("brown",), "off-white": ("white",),
    "ebony": ("black",), "onyx": ("black",), "metallic": ("silver", "gray"), "chrome": ("silver", "gray"), "steel": ("silver", "gray"),
    "brick red": ("red",), "rose pink": ("pink",), "slate gray": ("gray",), "slate grey": ("gray",), "clear": ("clear", "white", "gray", "silver"), "transparent": ("clear", "white", "gray", "silver"),
}

COLOUR_TERMS: dict[str, frozenset[str]] = {name.replace("_", " "): frozenset(f) for name, (_, f) in PALETTE.items()}
COLOUR_TERMS |= {"dark grey": COLOUR_TERMS["dark gray"], "light grey": COLOUR_TERMS["light gray"]}
COLOUR_TERMS |= {t: frozenset(f) for t, f in OTHER_TERMS.items()}
_LONGEST_FIRST = sorted(COLOUR_TERMS, key=lambda t: -len(t.split()))
_WORD = re.compile(r"[a-z]+(?:-[a-z]+)*")


def hex_rgb(h: str) -> tuple[float, float, float]:
    """'#e50000' -> (0.898, 0.0, 0.0)."""
    return tuple(round(int(h[k : k + 2], 16) / 255, 4) for k in (1, 3, 5))


def words(text: str) -> list[str]:
    return _WORD.findall(text.lower())


def tokens(text: str, noun_last: bool = True) -> list[tuple[str, bool]]:
    """``text`` as (token, is a colour term) pairs: a colour phrase is one token, longest match
    first ("light blue"). With ``noun_last`` a one-word colour that ends a text of several words is
    read as its noun ("orange", "lime", "plum" are fruit too): "orange" alone and "orange fruit"
    name the colour, "big pot in plum" still does not contradict a plum-coloured pot."""
    ws = words(text)
    out, i = [], 0
    while i < len(ws):
        for term in _LONGEST_FIRST:
            n = len(term.split())
            if ws[i : i + n] == term.split() and not (noun_last and n == 1 and 0 < i == len(ws) - 1):
                out.append((term, True))
                i += n
                break
        else:
            out.append((ws[i], False))
            i += 1
    return out


def colour_terms(text: str, noun_last: bool = True) -> list[str]:
    """The colour words and phrases of ``text`` in order (see :func:`tokens`)."""
    return [t for t, is_colour in tokens(text, noun_last) if is_colour]


def families(term: str) -> frozenset[str]:
    """The basic colours a colour word or phrase (or a ``COLORS`` name such as 'dark_green') names."""
    return COLOUR_TERMS.get(term.replace("_", " ").lower(), frozenset())


@functools.lru_cache(maxsize=4096)  # a handful of colour attributes, asked for per negative in detector training
def text_families(text: str) -> frozenset[str]:
    """The basic colours a colour attribute names ("sky blue" -> blue; "blue plastic" -> blue)."""
    return frozenset().union(*(families(t) for t in colour_terms(text, noun_last=False))) if text else frozenset()
