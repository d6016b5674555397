"""Free-form English -> one of the five skills and its object descriptions, or a refusal.

    from openmoo.freeform import understand
    u = understand("could you put the red apple in the white bowl?")
    u.text, u.skill, u.objects        # 'place red apple into white bowl', 'place_into', ('red apple', 'white bowl')
    u.verb_phrase, u.matched          # 'put' ~ 'put': the cosine between them is u.confidence (1.0 here)
    understand("sing a song")         # InstructionError: what was understood, why it is refused, the templates

    python -m openmoo.freeform "hand me the tennis ball please"          # understood: pick tennis ball
    python -m openmoo.freeform --bench tests/data/freeform_heldout6.tsv  # accuracy, refusals, wrong parses
    python -m openmoo.catalog_nouns --bench tests/data/spatial_heldout2.tsv  # the same, nouns mapped to the catalog's

How it works, top to bottom in :func:`understand`:

1. A canonical template instruction (``openmoo.instruction.parse`` succeeds and its objects are plain
   descriptions) is returned as that parse, confidence 1.0, without loading the text encoder.
2. Light rules normalise the text (case, punctuation, contractions, politeness: please, could you,
   I want you to, ...) and split it into object phrases, runs of words outside a closed vocabulary
   (articles, pronouns, prepositions, particles and common verbs), and a verb phrase, everything
   else. The verb comes first ("put X in Y") unless the sentence opens with its object ("X goes in Y").
3. Structure narrows the skills. Two objects: the relation word between them decides (next to,
   beside, close to, by, to -> move_near; in, into, inside -> place_into; "fill Y with X" ->
   place_into with the objects swapped; "on", "behind", "away from", ... -> refused), and the bare
   verb ("put", "drop", "bring") must be near one of the verbs that carry an object somewhere (the
   pick, move_near and place_into phrases). One object: pick, knock_over or place_upright, from
   the whole verb phrase with its particles ("push so it falls", "stand up", "hand me"); an object
   said alone ("the leftmost donut please") asks for it, as "hand me" does. Spatial references
   ("the second can from the left", "the one nearest the bowl") are read first, by rules
   (:func:`_find_references`), and a word of place never makes the verb ("right can" is no "right it").
4. The frozen MiniLM encoder (:mod:`openmoo.text`) gives the cosine of that phrase to the nearest
   canonical verb phrase (``CANONICAL``); it is the confidence.
5. Below ``THRESHOLD``, nearest to a two-object skill with one object ("move the mug"), or within
   ``MARGIN`` of another skill, the text is refused with an :class:`InstructionError` that says
   what was understood. Refusing is the designed way to fail: the parser never guesses silently.

The parser knows no catalog: objects are the user's descriptions ("tennis ball"), resolved later
by whoever builds the scene. Only :func:`understand` loads torch (lazily, through TextEncoder).
"""

from __future__ import annotations

import argparse
import functools
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path

from openmoo.instruction import EXAMPLES, TEMPLATES, Instruction, InstructionError, make, parse

# Cosine of the verb phrase to the nearest canonical phrase below which the text is refused, and the
# lead the best skill needs over the next. Chosen on tests/data/freeform_tuning.tsv only: every line
# there reads right for thresholds 0.45-0.50 (0.40 without a margin accepts "cut the orange" as pick;
# 0.55 refuses two good lines): the top of that range, since refusing is better than guessing. The
# margin guards near ties; at this threshold it decides nothing on the tuning set.
THRESHOLD = 0.5
MARGIN = 0.04
# "pick / grab / knock over the can next to the bowl" reads "next to the bowl" as which can when the
# verb is at least this close to a one-object skill's (and MARGIN closer than to moving it there);
# "position the can alongside the bowl" (0.62 to "place upright") stays move_near.
ONE_OBJECT_VERB = 0.8

# Per skill, the canonical verb phrases the encoder compares against (objects left out: the bare
# verb phrase separates synonyms from unrelated verbs far better than "verb it" does).
CANONICAL: dict[str, tuple[str, ...]] = {
    "pick": ("pick up", "pick", "grab", "take", "hand me", "lift", "get", "fetch", "give me", "pass me", "bring me",
             "grasp", "i want", "hand over", "pass over", "can i have", "snatch", "collect", "retrieve", "pluck",
             "seize", "grip", "take hold of", "hold up", "raise", "scoop up", "lift off", "nab", "snag", "hoist",
             "i need", "i would like"),
    "move_near": ("move near", "put next to", "place beside", "bring to", "set by", "move close to", "slide toward",
                  "push toward", "put near", "place near", "carry to", "bring next to", "slide next to", "shift near",
                  "nudge toward", "drag toward", "position next to", "place alongside", "set down beside",
                  "relocate next to", "scoot next to", "lay beside", "push up against", "leave next to", "park next to",
                  "group with", "put together with"),
    "knock_over": ("knock over", "knock down", "push over", "topple", "tip over", "make fall", "push so it falls",
                   "turn over", "lay on its side", "topple over", "tip", "bowl over", "make tumble", "overturn",
                   "push down", "tilt over", "bring down", "upset", "send toppling", "lay down flat", "flick over", "whack over",
                   "send over onto its side", "knock onto its side",
                   "push so it tips over", "make it tip over", "lying on its side"),
    "place_upright": ("stand up", "place upright", "set upright", "make stand", "stand upright", "put upright",
                      "turn upright", "make upright", "stand on its base", "right", "set right", "stand back up",
                      "put back up", "prop up", "set on its bottom", "put the right way up", "turn right side up",
                      "straighten", "stand on end", "set on end", "make vertical", "lift upright", "set back upright",
                      "tip back upright", "stand back upright", "sit up",
                      "get back on its feet", "put back on its feet", "standing",
                      "return to upright"),
    "place_into": ("put in", "put into", "drop into", "drop in", "place inside", "place in", "goes in", "throw in",
                   "toss into", "fill with", "deposit in", "store in", "stow in", "pop into", "tuck into", "insert into",
                   "pack into", "load into", "stick in", "dump in", "chuck in", "lower into", "slip into", "belongs in",
                   "put away in", "slot into", "set inside", "keep in", "bin in",
                   "dunk into", "stuff into", "yeet into"),
}
TWO_OBJECTS = {s for s, t in TEMPLATES.items() if "{1}" in t}
# Actions no skill does. A verb phrase nearer to one of these than to every skill's phrases is refused
# ("pour water into the bowl" is not place_into, "tell me a joke" not pick).
NOT_A_SKILL = ("tell me", "sing", "say", "show me", "describe", "explain", "fold", "pour", "fill up with water",
               "turn on", "switch on", "switch off", "open", "close", "shut", "wipe", "clean", "wash", "cut", "slice",
               "peel", "chop", "eat", "drink", "cook", "heat", "paint", "draw", "write", "break", "smash", "squeeze",
               "shake", "spin", "count", "look at", "find", "point at", "play", "dance", "sweep", "water", "plug in")

# --- the closed vocabulary: every word here ends an object phrase ---------------------------------
ARTICLES = frozenset((
    "the", "a", "an", "this", "that", "these", "those", "my", "your", "our", "his", "her", "their", "some", "any"
))
# Counts said before a set of objects ("there are three soap bars", "a couple of toy cars"): they
# determine, like articles, and are no part of the description.
QUANTIFIERS = frozenset(("few", "several", "couple", "bunch", "two", "three", "four", "five", "many", "2", "3", "4", "5"))
ARTICLES |= QUANTIFIERS
PRONOUNS = frozenset(("it", "its", "itself", "them", "they", "me", "us", "i", "you", "him", "one", "he", "she", "we", "her",
                      "which", "who", "thats"))
PARTICLES = frozenset((
    "up", "down", "over", "out", "back", "off", "away", "around", "across", "through", "upright", "vertical", "vertically",
    "straight", "right", "side", "way", "again", "and", "then", "so", "until", "till", "please", "kindly", "gently",
    "forward", "forwards", "backward", "backwards",
    "carefully", "now", "just", "also", "quickly", "slowly", "properly", "there", "here", "for", "of", "at", "to", "into",
    "in", "inside", "within", "near", "nearby", "beside", "besides", "by", "alongside", "adjacent", "next", "close", "closer",
    "nearer", "toward", "towards", "onto", "on", "from", "with", "under", "underneath", "above", "below", "behind", "front",
    "top", "between", "against", "little", "bit", "tad", "flat", "together", "touching", "where", "sure"
))
AUXILIARIES = frozenset((
    "is", "are", "be", "being", "been", "was", "were", "should", "must", "need", "needs", "has", "have", "had", "will",
    "would", "could", "shall", "might", "do", "does", "did", "let", "lets"
))
_VERBS = (
    "pick", "grab", "take", "hand", "give", "pass", "get", "fetch", "lift", "raise", "hold", "move", "put", "place", "set",
    "bring", "carry", "slide", "push", "pull", "shift", "drag", "knock", "topple", "tip", "tilt", "flip", "turn", "shove",
    "bump", "make", "cause", "stand", "fall", "drop", "toss", "throw", "insert", "pop", "stick", "lay", "go", "goes", "went",
    "gone", "belong", "want", "like", "fill", "load", "pack", "dump", "store", "tuck", "lower", "deposit", "rotate",
    "straighten", "prop", "position", "relocate", "nudge", "send", "tumble", "overturn", "seize", "grasp", "snatch",
    "retrieve", "collect", "leave", "keep", "sit", "rest", "sink", "lie", "hoist", "nab", "snag", "scoot", "flick", "whack", "grip", "find", "locate", "park", "fix", "dunk", "stuff",
    "group", "pair", "gather"
)


def _inflections(verb: str) -> set[str]:
    """verb, verbs, verbed, verbing ('place' -> placed, placing; 'drop' -> dropped, dropping)."""
    stem = verb.removesuffix("e")
    if len(verb) <= 4 and re.fullmatch(r"[a-z]*[^aeiou][aeiou][^aeiouwxy]", verb):  # drop, grab, tip: doubled
        stem = verb + verb[-1]
    return {verb, verb + ("es" if verb.endswith(("s", "sh", "ch", "x")) else "s"), stem + "ed", stem + "ing"}


VERBS = frozenset(w for v in _VERBS for w in _inflections(v)) | {"took", "taken", "put", "made", "held", "brought",
                                                                 "stood", "fell", "fallen", "thrown", "threw", "laid", "lying", "lain", "ends", "ended", "ending"}
FUNCTION = ARTICLES | PRONOUNS | PARTICLES | AUXILIARIES | VERBS
# Words that name a place in the scene, not an object to manipulate ("off the table", "on its side").
SCENE_WORDS = frozenset(("table", "air", "floor", "ground", "side", "base", "bottom", "end", "feet", "position", "way",
                         "gripper", "claw", "fingers", "jaws", "orientation"))
# The sentence opens with its object when its first verb is one of these ("the orange goes in the bin").
SUBJECT_VERBS = frozenset((
    "go", "goes", "belong", "belongs", "should", "must", "need", "needs", "has", "have", "is", "are", "be", "will", "would",
    "ends"
))

# Politeness and fillers, removed from the start (repeatedly) or the end of the sentence (after
# _words has dropped the fillers that may stand anywhere: please, thanks, hey, ...; FILLER_WORDS).
_LEADING = [tuple(p.split()) for p in (
    "i would like for you to", "i need you to", "go ahead and",
    "would you be so kind as to", "be so kind as to", "if you could", "if you would", "do me a favour and",
    "do me a favor and", "would you mind very much", "you can", "you could", "task", "command",
    "i would love to see", "let me see you", "can the robot", "could the robot", "will the robot", "can robot", "robot can you", "robot please",
    "would you mind", "could you", "can you", "would you", "will you", "hi", "hello", "ok", "okay", "robot",
    "now", "go and", "just", "and", "then", "first", "first of all", "firstly", "make sure that", "make sure")]
_TRAILING = [tuple(p.split()) for p in ("now", "right now", "robot", "ta", "a bit", "a little", "a little bit", "slightly",
                                         "if you can", "if you would", "if you could")]

RELATIONS: dict[tuple[str, ...], str] = {
    **{tuple(p.split()): "near" for p in (
        "next to", "right next to", "beside", "besides", "by", "near", "near to", "nearer to", "nearer", "close to",
        "closer to", "close by", "alongside", "alongside of", "adjacent to", "toward", "towards", "to", "up to", "against",
        "up against", "nearby", "near of")},
    **{tuple(p.split()): "into" for p in ("in", "into", "inside", "inside of", "within", "in to")},
    ("with",): "with",
    # spatial relations no skill has: a sentence using one is refused, not read as "near"
    **{tuple(p.split()): "other" for p in (
        "on", "onto", "on top of", "in front of", "behind", "under", "underneath", "above", "below", "from",
        "away from", "off", "out of", "across", "around", "between", "at", "over")},
}
RELATION_SKILL = {"near": "move_near", "into": "place_into", "with": "place_into"}
_GROUP_VERBS = frozenset(("group", "grouped", "pair", "paired", "gather", "together"))
_FILL_VERBS = frozenset(("fill", "fills", "filled", "filling", "load", "loads", "loaded", "loading", "stuff"))


# --- spatial and comparative references ("the second soda can from the left") -------------------
# Directions are the fixed head camera's (openmoo/camera.py: it looks at the table from the robot's
# side, +x to its right, +y away from it): left / right as seen in the image, front = nearest the
# camera (and the robot, which reaches in from the camera side: the bottom of the image), back =
# farthest from it (the top of the image). "The nearest / closest soda can" with no object after it
# means nearest the camera (front), "the farthest" farthest from it (back).
REFERENCE_KINDS = ("left", "right", "front", "back", "biggest", "smallest", "near", "far", "between", "other")
ORDINAL_WORDS = {"first": 1, "second": 2, "third": 3, "fourth": 4, "fifth": 5, "1st": 1, "2nd": 2, "3rd": 3, "4th": 4, "5th": 5}
_ORDINAL_SAY = {1: "first", 2: "second", 3: "third", 4: "fourth", 5: "fifth"}
_SIDES = {"left": "left", "right": "right", "front": "front", "back": "back", "rear": "back"}
_SUPERLATIVE_SIDES = {"leftmost": "left", "rightmost": "right", "frontmost": "front", "foremost": "front", "backmost": "back",
                      "rearmost": "back", "hindmost": "back", "nearest": "front", "closest": "front", "farthest": "back",
                      "furthest": "back"}
_SIZES = {"biggest": "biggest", "largest": "biggest", "bigger": "biggest", "larger": "biggest", "smallest": "smallest",
          "tiniest": "smallest", "smaller": "smallest"}
_TO_VIEWER = frozenset(("me", "you", "us", "robot", "camera", "gripper", "arm", "viewer"))  # "closest to me": front
# Words that can only be part of a reference here: one left over after the references are read is
# refused, never taken as (part of) an object's description.
REFERENCE_WORDS = (frozenset(ORDINAL_WORDS) | frozenset(_SUPERLATIVE_SIDES) | frozenset(_SIZES)
                   | {"left", "other", "middle", "centre", "center", "another", "last", "between", "rear"})
# "pick the can next to the bowl" (one-object verb): which can; "move the can next to the bowl": move_near.
NEAR_REFERENCE_WORDS = frozenset(("next to", "right next to", "beside", "besides", "by", "near", "near to", "close to",
                                  "close by", "alongside", "adjacent to", "closer to", "nearer to", "nearer"))
# Words between an object and its post-modifier: a relative clause ("the can that is on the left") or a
# participle ("the duck sitting / located between the bin and the basket").
_CLAUSE = frozenset(("that", "which", "is", "are", "thats", "sits", "stands", "lies", "sit", "stand", "lie", "sitting",
                     "standing", "lying", "located", "placed", "positioned", "situated"))
_RELATIVE = frozenset(("that", "which", "thats", "who"))
_FINITE = frozenset(("is", "are", "sits", "stands", "lies"))
# Side words that are also particles of a verb ("right the can", "set it right", "put it back"): read as
# a side before an object phrase at the start of the message, after an article or after a particle
# ("right can", "the right can", "pick up right can"); straight after a verb ("set right can") it is
# either, and is refused (_unread_side).
_SIDE_PARTICLES = frozenset(("right", "back"))
_FORWARD = {"forward": "front", "forwards": "front"}  # "the ball furthest forward"
# What the set a reference picks from can be said as, after the side: "the one on the left side of the table".
_SURFACES = frozenset(("table", "desk", "counter", "tabletop", "workspace"))
# Misspellings of reference words (one word each), and other ways of saying one: "left-hand" (its hyphen
# made two words), "right most", "most left", "in between", "counting from the left". Longest first.
_REFERENCE_TYPOS = {"rigth": "right", "rihgt": "right", "rigt": "right", "lfet": "left", "lefft": "left", "secnd": "second",
                    "seccond": "second", "scond": "second", "frist": "first", "thrid": "third", "betwen": "between",
                    "betweeen": "between", "bewteen": "between", "inbetween": "between", "nearst": "nearest",
                    "closests": "closest", "furthes": "furthest"}
_REFERENCE_SPELLINGS = sorted({
    **{(s, "hand"): (s,) for s in ("left", "right")},
    **{(s, "most"): (s + "most",) for s in ("left", "right", "front", "rear")},
    **{("most", s): (s + "most",) for s in ("left", "right", "front", "rear")},
    ("back", "most"): ("backmost",), ("most", "near"): ("nearest",), ("most", "close"): ("closest",),
    ("most", "far"): ("farthest",), ("closet", "to"): ("closest", "to"),
    **{(c, "from"): ("from",) for c in ("counting", "counted", "starting", "going")},
    ("in", "between"): ("between",), ("in", "the", "middle", "between"): ("between",),
    ("in", "the", "middle", "of"): ("between",),  # "the can in the middle of the mug and the bowl"
    **{(m, s): (s,) for m in ("far", "very", "extreme") for s in ("left", "right", "front", "back")},  # "the far left can"
    ("all", "the", "way"): (), ("way", "over"): ("over",),  # "the can all the way on the left", "way over on the right"
    ("farthest", "away"): ("farthest",), ("furthest", "away"): ("furthest",),  # "farthest away from the bowl"
}.items(), key=lambda kv: -len(kv[0]))


class ReferenceError(InstructionError):
    """A reference the parser found but cannot read ('the second soda can', 'the one on the left')."""


@dataclass(frozen=True)
class Reference:
    """Which one of the objects matching a description: ``kind`` (REFERENCE_KINDS), the ``ordinal``-th
    from that side or in that order (1 = the leftmost, the biggest, ...), and for near / far / between
    the descriptions of the objects it is placed by (one, or two for between)."""

    kind: str
    ordinal: int = 1
    anchors: tuple[str, ...] = ()

    def __post_init__(self):
        if self.kind not in REFERENCE_KINDS:
            raise ValueError(f"unknown reference kind {self.kind!r}; valid: {', '.join(REFERENCE_KINDS)}")
        need = {"near": 1, "far": 1, "between": 2}.get(self.kind, 0)
        if len(self.anchors) != need:
            raise ValueError(f"a {self.kind} reference takes {need} anchor object(s), got {self.anchors!r}")
        if not (isinstance(self.ordinal, int) and 1 <= self.ordinal <= 5) or (self.ordinal > 1 and self.kind not in _ORDERED):
            raise ValueError(f"ordinal {self.ordinal!r}: 1-5 for {', '.join(_ORDERED)}, 1 otherwise")

    @property
    def phrase(self) -> str:
        """In words, for 'understood: ...': 'the one on the left', 'the second one from the left'."""
        return self.say("one")

    def say(self, description: str) -> str:
        """The object with this reference in English that :func:`understand` reads back."""
        k, n = self.kind, self.ordinal
        if k in _SIDES_SAID:
            return f"the {_ORDINAL_SAY[n]} {description} from the {k}" if n > 1 else f"the {description} {_SIDES_SAID[k]}"
        if k in ("biggest", "smallest"):
            return f"the {_ORDINAL_SAY[n]} {k} {description}" if n > 1 else f"the {k} {description}"
        if k == "near":
            return f"the {description} nearest to the {self.anchors[0]}"
        if k == "far":
            return f"the {description} farthest from the {self.anchors[0]}"
        if k == "between":
            return f"the {description} between the {self.anchors[0]} and the {self.anchors[1]}"
        return f"the other {description}"


_ORDERED = ("left", "right", "front", "back", "biggest", "smallest")
_SIDES_SAID = {"left": "on the left", "right": "on the right", "front": "at the front", "back": "at the back"}


@dataclass
class _Ref:
    """A reference found in the words, before it is attached to its object."""

    kind: str | None  # None: an ordinal still waiting for its side ("the second can" ... "from the left")
    ordinal: int = 1
    anchors: tuple[str, ...] = ()
    # next: modifies the object phrase after it (a pre-modifier, or a reference that opens the message:
    # "counting from the left, grab the second duck"); prev: the one before; one: said of "one" ("the
    # one on the left", "the front one"), which stands for an object said elsewhere (_read finds which)
    attach: str = "next"
    words: str = ""


def _content(w: str) -> bool:
    return bool(w) and w not in FUNCTION and w not in REFERENCE_WORDS and not w.startswith("\x00")


def _phrase_at(words: list[str], i: int) -> tuple[str, int]:
    """The object phrase starting at ``i`` (articles skipped): its words and the index after it."""
    while i < len(words) and words[i] in ARTICLES:
        i += 1
    j = i
    while j < len(words) and _content(words[j]):
        j += 1
    return " ".join(words[i:j]), j


def _is_one(words: list[str], k: int) -> bool:
    """'one' at ``k`` stands for an object ('the one', 'that one', 'the front one'), not 'pick one'."""
    return words[k] == "one" and (k == 0 or words[k - 1] in ARTICLES or words[k - 1].startswith("\x00"))


def _normalise_references(words: list[str]) -> list[str]:
    """Misspelt reference words, and other spellings of one, as the patterns read them (_REFERENCE_TYPOS,
    _REFERENCE_SPELLINGS): 'the left-hand can' -> 'the left can', 'counting from the left' -> 'from the left'."""
    words = [_REFERENCE_TYPOS.get(w, w) for w in words]
    out, i = [], 0
    while i < len(words):
        for seq, rep in _REFERENCE_SPELLINGS:
            if tuple(words[i:i + len(seq)]) == seq:
                out.extend(rep)
                i += len(seq)
                break
        else:
            out.append(words[i])
            i += 1
    return out


def _find_references(words: list[str]) -> tuple[list[str], list[_Ref]]:
    """Replace every reference expression in ``words`` by a placeholder token ('\\x00k', function
    kind), returning the new words and the references in order. A word of REFERENCE_WORDS that fits
    no pattern is left in place (and refused later)."""
    scan = _Scan(words)
    i = 0
    while i < len(words):
        j = scan.pre_modifier(i)
        if j is None:
            j = scan.post_modifier(i)
        if j is None:
            scan.out.append(words[i])
            j = i + 1
        i = j
    return scan.out, scan.refs


class _Scan:
    """_find_references' state: the words, those read so far (``out``, each reference found replaced by
    its placeholder) and the references (``refs``). Each pattern method reads at index ``i`` and returns
    the index after what it read, or None where its pattern is not there."""

    def __init__(self, words: list[str]):
        self.words, self.n = words, len(words)
        self.out: list[str] = []
        self.refs: list[_Ref] = []

    def add(self, ref: _Ref) -> None:
        self.out.append(f"\x00{len(self.refs)}")
        self.refs.append(ref)

    def at(self, k: int) -> str:
        return self.words[k] if 0 <= k < self.n else ""

    def modified(self) -> str | None:
        """What a post-modifier here is said of (_Ref.attach): the object phrase just said, past a relative
        clause ('the can [that is] on the left'); 'one' ('the one on the left'); the next object, where no
        object has been said yet ('counting from the left, grab the second duck'); None where it can be
        said of nothing ('put it on the left': refused later)."""
        out, k = self.out, len(self.out)
        while k and out[k - 1] in _CLAUSE:
            k -= 1
        if k and _content(out[k - 1]):
            return "prev"
        if k and _is_one(out, k - 1):
            return "one"
        return None if any(_content(w) for w in out) else "next"

    def drop_clause(self) -> None:
        dropped = []
        while self.out and self.out[-1] in _CLAUSE:
            dropped.append(self.out.pop())
        # "the can is on the left" says where the can is, not which to take: without a relative pronoun
        # the copula stays in the verb phrase, so that the sentence is no bare request for the can
        if set(dropped) & _FINITE and not set(dropped) & _RELATIVE:
            self.out.append("is")

    def said_of(self, k: int, partitive: bool = True, bare: bool = False) -> str | None:
        """What a pre-modifier before ``k`` is said of: the object phrase there ('next'), or 'one' ('the
        front one'; with ``partitive``, 'the leftmost of the pears', read as 'the leftmost one of the
        pears'; not for a side: in 'to the left of the cans', 'left of the cans' is no reference; with
        ``bare``, a superlative with no noun: 'of the cans, grab the leftmost')."""
        w = self.at(k)
        if w == "one" or (partitive and w == "of" and _plural(_phrase_at(self.words, k + 1)[0])):
            return "one"
        if _content(w):
            return "next"
        return "one" if bare and self.out[-1:] == ["the"] else None

    # --- pre-modifiers: "the [second] leftmost / biggest / left / other soda can", "the front one"
    def pre_modifier(self, i: int) -> int | None:
        words, out = self.words, self.out
        w, nxt = words[i], self.at(i + 1)
        after_description = bool(out) and _content(out[-1])
        if w in ORDINAL_WORDS and (nxt in _SUPERLATIVE_SIDES or nxt in _SIZES) and (at := self.said_of(i + 2)):
            self.add(_Ref(_SUPERLATIVE_SIDES.get(nxt) or _SIZES[nxt], ORDINAL_WORDS[w], attach=at, words=f"{w} {nxt}"))
            return i + 2
        if w in ORDINAL_WORDS and not after_description:  # "the second from the left tennis ball"
            m = _side_phrase(words, i + 1)
            if m is not None and m[2] and (at := self.said_of(m[1])):
                self.add(_Ref(m[0], ORDINAL_WORDS[w], attach=at, words=" ".join(words[i:m[1]])))
                return m[1]
        if w in ORDINAL_WORDS and (at := self.said_of(i + 1)):
            self.add(_Ref(None, ORDINAL_WORDS[w], attach=at, words=w))
            return i + 1
        if w in _SUPERLATIVE_SIDES and (at := self.said_of(i + 1, bare=True)):
            j = i + 2 if nxt == "one" else _phrase_at(words, i + 1)[1]
            if w in _NEAR_FAR and self.at(j) in ("to", "from"):  # "the nearest can to the bowl"
                anchor, k = _phrase_at(words, j + 1)
                near = w in ("nearest", "closest")
                if anchor or self.at(k) in _TO_VIEWER:
                    out.extend(words[i + 1 : j])  # the object itself, then its reference
                    at = "one" if at == "one" else "prev"
                    if anchor and anchor.split()[-1] not in _TO_VIEWER:
                        self.add(_Ref("near" if near else "far", anchors=(anchor,), attach=at, words=" ".join(words[i:k])))
                    else:
                        self.add(_Ref("front" if near else "back", attach=at, words=" ".join(words[i:k + (not anchor)])))
                        k += not anchor
                    return k
            self.add(_Ref(_SUPERLATIVE_SIDES[w], attach=at, words=w))
            return i + 1
        if w in _SUPERLATIVE_SIDES and not after_description:  # "the furthest left can"
            m = _extreme_side(words, i + 1)
            if m is not None and (at := self.said_of(m[1])):
                self.add(_Ref(m[0], attach=at, words=" ".join(words[i:m[1]])))
                return m[1]
        if w in _SIZES and (at := self.said_of(i + 1, bare=True)):
            self.add(_Ref(_SIZES[w], attach=at, words=w))
            return i + 1
        if w in _SIDES and (at := self.said_of(i + 1, partitive=False)) and nxt not in SCENE_WORDS and _side_before(out, w):
            self.add(_Ref(_SIDES[w], attach=at, words=w))
            return i + 1
        if w == "other" and out[-1:] == ["the"] and _content(nxt):
            self.add(_Ref("other", words="other"))
            return i + 1
        return None

    # --- post-modifiers: "the soda can on the left / at the back / nearest to the bowl / between X and Y"
    def post_modifier(self, i: int) -> int | None:
        words = self.words
        w, nxt = words[i], self.at(i + 1)
        target = self.modified()
        if target is None:
            return None
        if target == "prev" and ((w == "the" and nxt in _POST_SUPERLATIVES) or (w in _INTENSIFIERS and nxt == "between")):
            return i + 1  # dropped: "the can that is the furthest to the right", "the can right between the mug and the bowl"
        # "the can over on the right", "the jar on the left one", "the second one from the left of the pears"
        m = _side_phrase(words, i + (w == "over" and nxt in ("on", "at", "in")), partitive=target == "one")
        if m is not None:
            kind, j, from_ = m
            if self.at(j) == "one" and not _content(self.at(j + 1)):
                j += 1
            return self.reference(_Ref(kind, attach=target, words=" ".join(words[i:j]) + (" (from)" if from_ else "")), j)
        if w in ORDINAL_WORDS:  # "the jar second from left", "the tomato which is the second from the left"
            m = _side_phrase(words, i + 1 + (nxt == "one"), partitive=target == "one")
            if m is not None and m[2]:
                return self.reference(_Ref(m[0], ORDINAL_WORDS[w], attach=target, words=" ".join(words[i:m[1]])), m[1])
        if w in _SUPERLATIVE_SIDES and w not in _NEAR_FAR:  # "the carrot that is most left" (-> leftmost)
            return self.reference(_Ref(_SUPERLATIVE_SIDES[w], attach=target, words=w), i + 1)
        if w in _NEAR_FAR and (m := _extreme_side(words, i + 1)):  # "furthest to the left", "farthest back"
            return self.reference(_Ref(m[0], attach=target, words=" ".join(words[i:m[1]])), m[1])
        if w in _NEAR_FAR:
            near = w in ("nearest", "closest")
            anchor, k = _phrase_at(words, i + 1 + (nxt in ("to", "from")))
            if not anchor and self.at(k) in _TO_VIEWER:
                anchor, k = "", k + 1
            elif anchor and anchor.split()[-1] in _TO_VIEWER:
                anchor = ""
            elif not anchor:
                return None  # refused later: nearest to what?
            kind = ("near" if near else "far") if anchor else ("front" if near else "back")
            return self.reference(_Ref(kind, anchors=(anchor,) if anchor else (), attach=target, words=" ".join(words[i:k])), k)
        if w == "between":
            a, j = _phrase_at(words, i + 1)
            b, k = _phrase_at(words, j + 1) if a and self.at(j) == "and" else ("", j)
            if b:
                return self.reference(_Ref("between", anchors=(a, b), attach=target, words=" ".join(words[i:k])), k)
        # "drop the duck next to the tissue box into the bin": a place follows, so "next to the tissue box"
        # says which duck (with no place after it, "next to" is where it goes: _near_as_reference decides)
        j = _after_phrase(words, i, _NEAR_PHRASES) if target == "prev" else i  # 'next to', 'beside'
        if j > i:
            anchor, k = _phrase_at(words, j)
            rel = _relation_at(words, k)
            if anchor and rel is not None and rel[0] in ("near", "into") and _phrase_at(words, rel[1])[0]:
                return self.reference(_Ref("near", anchors=(anchor,), attach="prev", words=" ".join(words[i:k])), k)
        return None

    def reference(self, ref: _Ref, end: int) -> int:
        """A post-modifier found: the clause words before it go, it takes their place."""
        self.drop_clause()
        self.add(ref)
        return end


_NEAR_FAR = frozenset(("nearest", "closest", "farthest", "furthest"))
_POST_SUPERLATIVES = frozenset(ORDINAL_WORDS) | frozenset(_SUPERLATIVE_SIDES)
_INTENSIFIERS = frozenset(("right", "just", "directly", "exactly"))
_SIDE_TAILS = (("hand", "side"), ("side",), ("end",), ("edge",), ("row",), ("corner",))  # "on the left side", "in the back row"
_NEAR_PHRASES = sorted((tuple(p.split()) for p in NEAR_REFERENCE_WORDS), key=len, reverse=True)


def _side_before(out: list[str], side: str) -> bool:
    """Whether a side word said next is a pre-modifier ('the right can', 'left can'): after an article, at
    the start of the message, or (for a side that is no verb particle) after any word but a description."""
    said = [w for w in out if not w.startswith("\x00")]
    if not said or said[-1] in ("the", "this", "that"):
        return True
    return not _content(said[-1]) and (side not in _SIDE_PARTICLES or said[-1] not in VERBS)


def _after_phrase(words: list[str], i: int, phrases) -> int:
    """The index after the first of ``phrases`` (word tuples) found at ``i``, or ``i``."""
    for p in phrases:
        if tuple(words[i:i + len(p)]) == p:
            return i + len(p)
    return i


def _relation_at(words: list[str], i: int) -> tuple[str, int] | None:
    """The kind of the relation phrase at ``i`` (RELATIONS, longest first) and the index after it."""
    for n in (3, 2, 1):
        if i + n <= len(words) and tuple(words[i:i + n]) in RELATIONS:
            return RELATIONS[tuple(words[i:i + n])], i + n
    return None


def _of_surface(words: list[str], j: int) -> int:
    """The index after 'of [the] table' at ``j`` ('on the left side of the table'), or ``j``."""
    k = j + 1 + (j + 1 < len(words) and words[j + 1] == "the")
    return k + 1 if j < len(words) and words[j] == "of" and k < len(words) and words[k] in _SURFACES else j


def _side_phrase(words: list[str], i: int, partitive: bool = False) -> tuple[str, int, bool] | None:
    """'on / to / at / in / from [the] [far / very] left|right|front|back [side / end / hand side] [of the
    table]' or 'in front' at ``i``, not followed by 'of' another object (that is relative to it: refused):
    (kind, index after it, whether it said 'from'). With ``partitive`` (said of 'one'), 'from the left of
    the pears' counts in a set, left to be read as that ('the second one from the left of the pears')."""
    n = len(words)
    if i + 1 < n and words[i] == "in" and words[i + 1] == "front":
        j = _of_surface(words, i + 2)
        return None if j < n and words[j] == "of" else ("front", j, False)
    if i >= n or words[i] not in _SIDE_PREPOSITIONS:
        return None
    j = i + 1
    if j < n and words[j] == "the":
        j += 1
    if j < n and words[j] in ("far", "very"):
        j += 1
    if j >= n or words[j] not in _SIDES:
        return None
    kind = _SIDES[words[j]]
    j += 1
    j = _of_surface(words, _after_phrase(words, j, _SIDE_TAILS))  # 'left [hand side]', 'back [row]'
    if j < n and words[j] == "of" and not (partitive and words[i] == "from" and _plural(_phrase_at(words, j + 1)[0])):
        return None
    return kind, j, words[i] == "from"


def _extreme_side(words: list[str], i: int) -> tuple[str, int] | None:
    """'[to / towards] [the] left / right / front / back / forward [of the table]' at ``i``, after furthest /
    closest / ...: (kind, index after it); None before 'of' another object."""
    n, j = len(words), i
    if j < n and words[j] in ("to", "towards", "toward"):
        j += 1
    if j < n and words[j] == "the":
        j += 1
    kind = (_SIDES.get(words[j]) or _FORWARD.get(words[j])) if j < n else None
    if kind is None:
        return None
    j = _of_surface(words, _after_phrase(words, j + 1, _SIDE_TAILS))
    return None if j < n and words[j] == "of" else (kind, j)


def _plural(description: str) -> bool:
    """'pears', 'chip bags', 'boxes' (not 'glass', 'thermos', 'cactus'): a set, said to pick one from."""
    w = description.split()[-1] if description else ""
    return len(w) > 3 and w.endswith("s") and not w.endswith(("ss", "us", "os", "is"))


def _singular(description: str) -> str:
    """The description of one of a set said in the plural ('so there are a few chip bags, grab the one on
    the left' -> 'chip bag'): berries -> berry, tomatoes -> tomato (not shoes), boxes / peaches -> box /
    peach, pears -> pear. English rules, no catalog: an irregular plural stays as said."""
    if not _plural(description):
        return description
    *head, w = description.split()
    if w.endswith("ies"):
        w = w[:-3] + "y"
    elif w.endswith(("ches", "shes", "xes", "zes", "sses")) or (w.endswith("oes") and len(w) > 6):
        w = w[:-2]
    else:
        w = w[:-1]
    return " ".join(head + [w])


_SIDE_PREPOSITIONS = frozenset(("on", "to", "at", "in", "from", "towards", "toward"))


def _unread_side(words: list[str]) -> str | None:
    """A side said where no reference was read from it: 'on the right' said of no object ('put it on the
    right'), or 'right' / 'back' straight before an object after a verb ('set right can': 'set right' or
    'the right can'?). Refused: a side word left in the verb phrase would read as standing something up."""
    for i, w in enumerate(words):
        m = _side_phrase(words, i)
        if m is not None:
            return " ".join(words[i:m[1]])
        said = words[i:i + 3]
        if len(said) == 3 and w in _SIDE_PREPOSITIONS and said[1] in ARTICLES and said[2] in _SIDES:
            return " ".join(said)  # "to your right": whose right?
        if w in _SIDES and i + 1 < len(words) and _content(words[i + 1]) and words[i + 1] not in SCENE_WORDS:
            return f"{w} {words[i + 1]}"
    return None


@dataclass(frozen=True)
class Understood:
    """What :func:`understand` read: the canonical instruction and how sure it is."""

    instruction: Instruction
    confidence: float  # cosine of the verb phrase to ``matched``; 1.0 for a canonical template
    verb_phrase: str  # the words that were not objects, as compared ('' for a canonical template)
    matched: str  # the nearest canonical verb phrase, or the template for a canonical instruction
    # per instruction object, which of the objects matching its description it is ("the soda can on
    # the left"), None where the description alone says it; () is read as no reference anywhere
    references: tuple[Reference | None, ...] = ()

    def __post_init__(self):
        refs = tuple(self.references) + (None,) * (len(self.instruction.objects) - len(self.references))
        object.__setattr__(self, "references", refs[: len(self.instruction.objects)])

    @property
    def skill(self) -> str:
        return self.instruction.skill

    @property
    def objects(self) -> tuple[str, ...]:
        return self.instruction.objects

    @property
    def text(self) -> str:
        return self.instruction.text

    @property
    def described(self) -> str:
        """The canonical instruction with each reference after its object: 'pick soda can (the one on the left)'."""
        return self.instruction.verb.format(*(o if r is None else f"{o} ({r.phrase})" for o, r in zip(self.objects, self.references)))

    @property
    def spoken(self) -> str:
        """The canonical instruction with the references said in English, which :func:`understand`
        reads back to the same instruction and references ('pick the soda can on the left'); the
        canonical text itself where there are none."""
        if not any(self.references):
            return self.text
        return self.instruction.verb.format(*(o if r is None else r.say(o) for o, r in zip(self.objects, self.references)))

    def __str__(self) -> str:
        how = "template" if not self.verb_phrase else f"{self.verb_phrase!r} ~ {self.matched!r}, confidence {self.confidence:.2f}"
        return f"understood: {self.described} ({how})"


@dataclass
class _Reading:
    """The rules' split of one sentence, kept for the refusal message."""

    objects: list[str] = field(default_factory=list)
    verb_phrase: str = ""
    relation: str | None = None  # near / into / with / other
    relation_words: str = ""
    references: list = field(default_factory=list)  # per object: Reference or None
    reference_error: str | None = None  # a reference that was found but cannot be read
    lead: str = ""  # the verb phrase's words before the first object ("pick up"), between two, after the last ("over")
    between: str = ""
    tail: str = ""


def understand(text: str, threshold: float = THRESHOLD, margin: float = MARGIN) -> Understood:
    """Read ``text`` as one of the five skills with its objects, or raise :class:`InstructionError`.

    A message whose whole text is refused is read again clause by clause, longest run of clauses first
    ("Alright robot, show me what you've got: pick up the red brick." -> "pick up the red brick"; "put
    the ball in the bin! He's five :)" -> "put the ball in the bin"), the later of two equally long
    runs first. The first run that reads is the reading; when none does, the whole text's refusal stands."""
    try:
        return _understand(text, threshold, margin)
    except InstructionError as whole:
        if not isinstance(text, str):
            raise
        parts = [p for p in _CLAUSE_BREAK.split(text) if p and p.strip(" ,.!?:;-)(")]
        if len(parts) > MAX_CLAUSES:  # a message, not a text to search: at most 20 runs to read
            raise
        for n in range(len(parts) - 1, 0, -1):
            for i in range(len(parts) - n, -1, -1):  # later first: a request follows its preamble
                span = " ".join(parts[i:i + n])
                try:
                    return _understand(span, threshold, margin, whole=False)
                except InstructionError:
                    continue
        raise whole from None


MAX_CLAUSES = 6
# Where a message's clauses meet: a sentence end, a colon, a dash between words, a comma.
_CLAUSE_BREAK = re.compile(r"(?<=[.!?:;,])\s+|\s+-+\s+|:\)|:\(")


def _understand(text: str, threshold: float, margin: float, whole: bool = True) -> Understood:
    if not isinstance(text, str):
        raise InstructionError(f"instruction must be text, got {type(text).__name__}; write one of the templates:\n{_templates()}")
    canonical = _canonical(text)
    if canonical is not None:
        return Understood(canonical, 1.0, "", canonical.verb)
    reading = _read(text)
    if reading.reference_error:
        _refuse(text, reading, reading.reference_error, ReferenceError)
    if len(reading.objects) == 2 and reading.relation == "near" and reading.relation_words in NEAR_REFERENCE_WORDS:
        _near_as_reference(text, reading, threshold, margin)
    if whole and len(reading.objects) == 1 and set(reading.verb_phrase.split()) <= _ELLIPTIC_WORDS:
        # "the leftmost donut please": the object alone is asked for; not in a clause of a message that
        # did not read ("so there are a few chip bags, <refused>"): there it is what the rest was about
        reading.verb_phrase = ELLIPTIC_VERB
    if not reading.objects:
        _refuse(text, reading, "it names no object (say which, e.g. 'the red apple')")
    if len(reading.objects) > 2:
        _refuse(text, reading, f"it names {len(reading.objects)} objects; a skill takes one or two")
    if not reading.verb_phrase or (len(reading.objects) == 1 and all(w in _NOT_A_VERB for w in reading.verb_phrase.split())
                                   and reading.verb_phrase not in _SAID_AS_VERBS):  # "i need" is all auxiliary
        _refuse(text, reading, "it says nothing to do with the object")
    if not re.fullmatch(r"[a-z ]+", reading.verb_phrase):  # the encoder scores any string; the rules read English
        _refuse(text, reading, f"the verb phrase {reading.verb_phrase!r} is not English words")
    if len(reading.objects) == 2:
        if reading.relation not in RELATION_SKILL:
            said = f"{reading.relation_words!r}, which no skill has" if reading.relation_words else "nothing"
            _refuse(text, reading, f"two objects, and between them {said}: a second object needs 'near' (next to, beside, by, "
                                   "close to, ...) or 'into' (in, inside, ...)")
        # The relation decides the skill; the verb only has to be one that carries an object somewhere.
        # It is compared bare ("wash in" -> "wash"): with the relation word left in, "wash in" is as
        # close to "put in" as "move into" is.
        skill = RELATION_SKILL[reading.relation]
        objects = reading.objects[::-1] if reading.relation == "with" else reading.objects
        compared = _bare(reading.verb_phrase)
        if _is_statement(reading.verb_phrase):  # "the ball should be next to the mug": the relation says it all
            confidence, matched = 1.0, reading.verb_phrase
        else:
            confidence, matched = _nearest(compared, _transfer_phrases())
    else:
        compared = reading.verb_phrase
        scores = {s: _nearest(compared, phrases) for s, phrases in CANONICAL.items()}
        skill = max(scores, key=lambda s: scores[s][0])
        if skill == "place_upright" and (side := _upright_from_side(reading, threshold, margin)):
            which = f"to say which, say {Reference(_SIDES[side]).say('soda can')!r}; " if side in _SIDES else ""
            _refuse(text, reading, f"{compared!r} reads as place_upright only with {side!r}, a word of where things are, not "
                                   f"of what to do with them ({which}to stand it up, 'stand the soda can upright')",
                    ReferenceError)
        if scores[skill][0] >= threshold and skill in TWO_OBJECTS:
            _refuse(text, reading, f"{compared!r} reads as {skill} ({scores[skill][1]!r}, {scores[skill][0]:.2f}), "
                                   f"which needs a second object, e.g. {EXAMPLES[skill]!r}")
        runner_up = max((s for s in scores if s != skill), key=lambda s: scores[s][0])
        if scores[skill][0] >= threshold and scores[skill][0] - scores[runner_up][0] < margin:
            _refuse(text, reading, f"{compared!r} is as close to {runner_up} ({scores[runner_up][0]:.2f}) as to "
                                   f"{skill} ({scores[skill][0]:.2f})")
        objects = reading.objects
        confidence, matched = scores[skill]
    other, other_phrase = _nearest(compared, NOT_A_SKILL)
    if other > confidence:
        _refuse(text, reading, f"{compared!r} reads as {other_phrase!r} ({other:.2f}, against {matched!r} {confidence:.2f}), "
                               "which none of the skills does")
    if confidence < threshold:
        _refuse(text, reading, f"{compared!r} is not close enough to any way of saying what to do (nearest: {skill} "
                               f"{matched!r} at {confidence:.2f} < threshold {threshold:.2f})")
    refs = reading.references[::-1] if reading.relation == "with" else reading.references
    _check_references(text, reading, objects, refs)
    try:
        if len(objects) == 2 and objects[0] == objects[1] and all(refs):  # "the soda can on the left ... the other soda can"
            make(skill, objects[0], objects[1] + " ")  # every check but the one the references answer
            ins = Instruction(skill, TEMPLATES[skill], tuple(objects))
        else:
            ins = make(skill, *objects)
    except InstructionError as e:  # the same object twice
        raise InstructionError(f"instruction {text!r}, read as {skill} of {', '.join(map(repr, objects))}: {e}") from None
    return Understood(ins, confidence, compared, matched, tuple(refs))


# An object said alone, with nothing to do ("the leftmost donut please", "left can", "of the pears, the one
# nearest the bin") asks for it, as "hand me ..." does: the reading compares that verb. Only these words
# may stand beside it ('one' and 'of' from "the one ... of the pears"); "the can is on the left" (a copula)
# says where the can is, and is refused as before.
ELLIPTIC_VERB = "hand me"
_ELLIPTIC_WORDS = frozenset(("one", "of", "so", "just", "now", "please", "kindly"))


def _upright_from_side(reading: _Reading, threshold: float, margin: float) -> str | None:
    """The word of place (_WHERE_WORDS) a place_upright reading rests on: the verb phrase has 'right' /
    'back' / 'side' / ... where it may say where ('the can right', 'put the can back', 'side can'), and
    without it does not read as upright. None where it reads as upright without it ('stand the can back'
    -> 'stand'), or says upright with it: 'right' as the verb straight before its object ('right the
    can', 'the can fell, right it'), after set / put / turn ('set it right'), in 'right side up', 'the
    right way up'; 'back' before up / upright / on ('put it back up', 'back on its feet') or to / into
    standing, upright; 'on end'. A word of place never stands something up alone."""
    words = reading.verb_phrase.split()

    def says_upright(t: int) -> bool:
        w, before, after = words[t], words[t - 1] if t else "", words[t + 1:t + 3]
        if w == "back":
            return after[:1] in (["up"], ["upright"], ["on"]) or (after[:1] in (["to"], ["into"]) and after[1:] in
                                                                   (["standing"], ["upright"]))
        if w == "side":
            return before == "right" and after[:1] == ["up"]
        if w == "end":
            return before == "on"
        if w != "right":
            return False
        opens = t == 0 and (reading.lead.split()[-1:] == ["right"] or after[:1] in (["it"], ["them"]))
        return opens or before in _RIGHT_AFTER or after == ["side", "up"] or after[:1] == ["way"]

    sides = [t for t, w in enumerate(words) if w in _WHERE_WORDS and not says_upright(t)]
    if not sides:
        return None
    rest = [w for t, w in enumerate(words) if t not in sides]
    # what is left must say something: a verb, or a particle of standing up ('up'), not 'at' or 'to one'
    if any(w not in _NOT_A_VERB and (w not in PARTICLES or w in _UPRIGHT_PARTICLES) for w in rest):
        scores = {s: _nearest(" ".join(rest), phrases)[0] for s, phrases in CANONICAL.items()}
        if scores["place_upright"] >= threshold and all(scores["place_upright"] - v >= margin for k, v in scores.items()
                                                        if k != "place_upright"):
            return None
    return words[sides[0]]


_UPRIGHT_PARTICLES = frozenset(("up", "upright", "vertical", "vertically"))
_RIGHT_AFTER = frozenset(("set", "put", "turn", "get", "it", "them"))  # "set it right", "put the can right"
_WHERE_WORDS = frozenset(_SIDES) | frozenset(("side", "far", "very", "most", "hand", "end", "edge", "corner", "row", "middle",
                                              "centre", "center"))


def _near_as_reference(text: str, reading: _Reading, threshold: float, margin: float) -> None:
    """'pick the can next to the bowl': a verb that is clearly one of a one-object skill (cosine at least
    ``ONE_OBJECT_VERB``, and ``margin`` above the nearest way of moving an object somewhere), with
    nothing but the relation between the objects: the bowl says which can, and there is one object.
    Anything else ('move / put / place / bring the can next to the bowl', 'grab X and put it beside
    Y') is left to the two-object reading, move_near, as before references existed."""
    # nothing but the relation, or a relative clause before it ("the bottle that is next to the bin")
    between = [w for w in reading.between.split() if w not in reading.relation_words.split() and w not in _CLAUSE]
    # the last action is the one done ("the bottle next to the bin is lying down, stand it up")
    phrase = " ".join(_last_clause(" ".join(p for p in (reading.lead, reading.tail) if p).split()))
    if between or not phrase or not re.fullmatch(r"[a-z ]+", phrase):
        return
    # "set / get / put the can by the bowl": where it goes; unless a particle makes the verb one of a
    # one-object skill ("push the candle next to the box over", "put the can by the bowl upright")
    if set(_bare(phrase).split()) & _CARRYING_VERBS and not set(phrase.split()) & _ONE_OBJECT_PARTICLES:
        return
    one = max((_nearest(phrase, CANONICAL[s]) + (s,) for s in CANONICAL if s not in TWO_OBJECTS), key=lambda t: t[0])
    move = _nearest(phrase, _move_phrases())
    if one[0] < max(threshold, ONE_OBJECT_VERB) or one[0] < move[0] + margin:
        return
    target, anchor = reading.objects
    if reading.references[0] is not None or reading.references[1] is not None:
        _refuse(text, reading, f"'{reading.relation_words} the {anchor}' says which {target}; give it no other reference", ReferenceError)
    reading.objects = [target]
    reading.references = [Reference("near", 1, (anchor,))]
    reading.relation, reading.relation_words = None, ""
    reading.verb_phrase = phrase


_ONE_OBJECT_PARTICLES = frozenset(("over", "upright"))
_SAID_AS_VERBS = frozenset(p for phrases in CANONICAL.values() for p in phrases)
# Verbs that say where an object ends when a place follows them ("get the lemon near the basket",
# "I want the cupcake next to the plate"): with one of these, "next to Y" is the destination, not which X.
_CARRYING_VERBS = frozenset(w for v in ("move", "put", "place", "set", "bring", "carry", "slide", "push", "shift", "drag",
                                        "get", "want", "like", "have", "need", "leave", "keep", "position", "relocate",
                                        "nudge", "stick", "lay", "sit", "rest") for w in _inflections(v)) | {"laid"}


@functools.lru_cache(maxsize=1)
def _move_phrases() -> tuple[str, ...]:
    """The verb phrases of move_near and place_into: those that carry an object to another."""
    return CANONICAL["move_near"] + CANONICAL["place_into"]


def _check_references(text: str, reading: _Reading, objects: list[str], refs: list) -> None:
    """'the other X' needs the other object to be an X said some other way; two objects with the same
    description need a reference each (which X moves near which?)."""
    for k, r in enumerate(refs):
        if r is None or r.kind != "other":
            continue
        other = 1 - k if len(objects) == 2 else None
        if other is None or objects[other] != objects[k] or refs[other] is None or refs[other].kind == "other":
            _refuse(text, reading, f"'the other {objects[k]}': other than which? Say which {objects[k]} another way, e.g. "
                                   f"{Reference('left').say(objects[k])!r}", ReferenceError)
    if len(objects) == 2 and objects[0] == objects[1] and not all(refs):
        _refuse(text, reading, f"it names {objects[0]!r} twice: say which is which, e.g. "
                               f"{Reference('left').say(objects[0])!r} and {Reference('other').say(objects[0])!r}", ReferenceError)
    for r in refs:
        for a in (r.anchors if r is not None else ()):
            if a in objects:
                _refuse(text, reading, f"{r.phrase!r}: the {a} it is placed by is also an object of the instruction", ReferenceError)


def _canonical(text: str) -> Instruction | None:
    """The template parse when the text is one, with plain object descriptions: words, no punctuation,
    none of the closed vocabulary ('pick the brown potato up' fits "pick {0}" with object 'brown
    potato up', and 'Pick the orange peach.' with 'orange peach.': both are free text)."""
    try:
        ins = parse(text)
    except InstructionError:
        return None
    plain = all(re.fullmatch(r"[\w'\u2019-]+( [\w'\u2019-]+)*", o)
                and not any(w in FUNCTION or w in REFERENCE_WORDS or w in FILLER_WORDS for w in _raw_words(o))
                for o in ins.objects)
    return ins if plain else None


def _raw_words(text: str) -> list[str]:
    """Lower-case words, contractions expanded, nothing dropped."""
    text = text.lower().replace("\u2019", "'")
    for pat, rep in _CONTRACTIONS:
        text = re.sub(pat, rep, text)
    return re.sub(r"[^\w]+", " ", text.replace("'", " ")).split()


def _words(text: str) -> list[str]:
    text = _front(text.lower().replace("\u2019", "'"))
    text = re.sub(r"[,;:.!?]+\s*(?:can|could|would|will) you\b(?=\s+\w)", " then ", text)  # "X fell over, can you stand it up"
    text = re.sub(r"[.!?]+\s+(?=\w)", " then ", text)  # a sentence ends its object phrase ("... the bowl! he is five")
    text = re.sub(r"\s*;\s*", " then ", text)  # "the candle is lying down; stand it up"
    # "the can is on its side, fix it": a comma before a verb starts the action
    text = re.sub(r",\s*(\w+)", lambda m: f" then {m.group(1)}" if m.group(1) in _CLAUSE_VERBS else f" {m.group(1)}", text)
    words = [_CHAT.get(w, w) for w in _raw_words(text)]
    return _drop_fillers([w for w in words if not re.fullmatch(r"ple+a*s+e*|pl[sz]", w)])


def _drop_fillers(words: list[str]) -> list[str]:
    """Chat fillers and hedges anywhere in the sentence ("um", "lol", "when you get a sec", "as well")."""
    out, i = [], 0
    while i < len(words):
        j = _after_phrase(words, i, _FILLER_PHRASES)
        if j > i:
            i = j
            continue
        if words[i] not in FILLER_WORDS:
            out.append(words[i])
        i += 1
    return out


_CLAUSE_VERBS = frozenset(("fix", "stand", "put", "place", "set", "pick", "grab", "take", "lift", "knock", "push",
                           "move", "bring", "drop", "make", "get", "tip", "topple", "hand", "give", "turn"))
_CHAT = {"u": "you", "pls": "please", "plz": "please", "thx": "thanks", "ur": "your", "teh": "the", "hte": "the"}
# Interjections, hedges and chat words that say nothing of the task, dropped wherever they stand.
FILLER_WORDS = frozenset(("um", "umm", "uh", "uhh", "erm", "er", "hmm", "oh", "ah", "yo", "hey", "lol", "lmao", "gg", "ez",
                          "fr", "bestie", "dear", "mate", "pal", "buddy", "dude", "bro", "boom", "maybe", "perhaps",
                          "sorry", "already", "thx", "thanks", "cheers", "please", "kindly", "actually", "alright", "allright"))
_FILLER_PHRASES = [tuple(p.split()) for p in sorted((
    "when you get a sec", "when you get a second", "when you get a chance", "when you have a moment", "when you can",
    "if that is ok", "if that is okay", "if it is ok", "if it is okay", "if it is not too hard", "if you do not mind",
    "thank you so much", "thank you very much", "thank you", "thanks a lot", "excuse me", "i think", "i guess", "let us see you",
    "be a dear and", "be a love and", "do the needful and", "please do one thing", "do one thing", "real quick",
    "as well", "no cap", "right away", "at once", "if possible", "for me"), key=lambda p: -len(p.split()))]


_PLACE_FIRST = r"\s*(next to|beside|by|near|close to|in|into|inside)\s+"


def _front(text: str) -> str:
    """A place said first, moved after the object: 'next to the bin, put the apple' -> 'put the apple
    next to the bin'; 'beside the bin is where I want the apple' -> 'I want the apple beside the bin';
    'in the bin goes the apple' -> 'the apple goes in the bin'; 'into the bin with the apple!' ->
    'put the apple into the bin'."""
    text = text.strip()
    if m := re.match(_PLACE_FIRST + r"([^,]+?)\s+is where\s+(.+)$", text):
        return f"{m.group(3).rstrip('.!? ')} {m.group(1)} {m.group(2)}"
    if m := re.match(_PLACE_FIRST + r"(?!.*,)(.+?)\s+goes\s+(.+)$", text):
        return f"{m.group(3).rstrip('.!? ')} goes {m.group(1)} {m.group(2)}"
    if m := re.match(r"\s*(into|in)\s+(?!.*,)(.+?)\s+with\s+(.+)$", text):
        return f"put {m.group(3).rstrip('.!? ')} {m.group(1)} {m.group(2)}"
    if m := re.match(_PLACE_FIRST + r"([^,]+),\s*(.+)$", text):
        return f"{m.group(3).rstrip('.!? ')} {m.group(1)} {m.group(2)}"
    if m := re.match(_PLACE_FIRST + r"(.+?)\s+((?:please\s+)?(?:" + "|".join(sorted(_CLAUSE_VERBS)) + r")\b.*)$", text):
        return f"{m.group(3).rstrip('.!? ')} {m.group(1)} {m.group(2)}"
    return text


_CONTRACTIONS = [(r"\bit's\b", "it is"), (r"\bi'd\b", "i would"), (r"\bi'm\b", "i am"), (r"\blet's\b", "let us"),
                 (r"n't\b", " not"), (r"'ll\b", " will"), (r"'re\b", " are"), (r"'ve\b", " have"), (r"'s\b", "")]


def _strip(words: list[str]) -> list[str]:
    """Politeness and fillers off both ends ("could you please ... for me, thanks"), a polite frame
    ending in 'if you could' ("I'd love it if you could ..."), and a purpose clause at the end
    ("... so I can see it"; "so it falls" stays: it says what to do)."""
    for i in range(min(len(words) - 3, 8)):
        if words[i:i + 2] == ["if", "you"] and words[i + 2] in ("could", "would", "can", "will"):
            words = words[i + 3:]
            break
    for i in range(min(len(words) - 3, 6)):  # "my daughter wants you to ...", "... wants to see you ..."
        if words[i] in ("want", "wants", "like", "likes") and words[i + 1:i + 3] in (["you", "to"], ["to", "see"]):
            words = words[i + 3:]
            if words[:1] == ["you"]:
                words = words[1:]
            break
    if "without" in words[1:]:  # "... without dropping it": how, not what
        words = words[:words.index("without", 1)]
    for i in range(1, len(words) - 1):
        if words[i] == "so" and (words[i + 1] in ("i", "we", "you") or words[i + 1:i + 3] in (["that", "i"], ["that", "we"])
                                 or words[i + 2:i + 3] == ["can"]):  # "... so it can sleep", "so they can be friends"
            words = words[:i]
            break
    changed = True
    while changed and words:
        changed = False
        for p in _LEADING:
            if tuple(words[:len(p)]) == p and len(words) > len(p):
                words, changed = words[len(p):], True
                break
        for p in _TRAILING:
            if len(words) > len(p) and tuple(words[-len(p):]) == p:
                words, changed = words[:-len(p)], True
                break
    return words


def _read(text: str) -> _Reading:
    """Split normalised words into object phrases (runs of words outside the closed vocabulary) and
    the verb phrase (the rest, articles dropped), and find the relation between two objects."""
    words, refs = _find_references(_normalise_references(_strip(_words(text))))
    reading = _Reading()
    if not words:
        return reading
    kinds = ["f" if w in FUNCTION or w.startswith("\x00") else "c" for w in words]
    # The first word is the verb ("snatch the ball") unless the sentence opens with its object
    # ("the orange goes in the bin", "orange goes in bin"): then the object's run is followed by a
    # subject verb, or by a reference said of it ("candle nearest the mug": a verb takes no reference).
    if kinds[0] == "c" and words[0] not in _OBJECT_OPENERS:
        first_f = next((i for i, k in enumerate(kinds) if k == "f"), len(words))
        rest = [w for w in words[first_f:] if not w.startswith("\x00")]
        referred = first_f < len(words) and words[first_f].startswith("\x00") and refs[int(words[first_f][1:])].attach == "prev"
        if not (rest and rest[0] in SUBJECT_VERBS) and not referred:
            kinds[0] = "f"
    runs: list[tuple[str, list[str]]] = []
    for w, k in zip(words, kinds):
        if runs and runs[-1][0] == k:
            runs[-1][1].append(w)
        else:
            runs.append((k, [w]))
    runs = _repeated(_places(runs))
    merged: list[tuple[str, list[str]]] = []
    for k, ws in runs:
        if merged and merged[-1][0] == k:
            merged[-1][1].extend(ws)
        else:
            merged.append((k, list(ws)))
    reading.objects = [" ".join(ws) for k, ws in merged if k == "c"]
    phrase: list[str] = []
    n_obj = 0
    found: list[list[_Ref]] = [[] for _ in reading.objects]
    ones: set[int] = set()  # the objects "the one ..." stands for
    lead: list[str] = []
    between: list[str] = []
    tail: list[str] = []
    for k, ws in merged:
        if k == "c":
            n_obj += 1
            continue
        for x, w in enumerate(ws):
            if w.startswith("\x00"):
                ref = refs[int(w[1:])]
                if ref.attach == "one":
                    at = _one_stands_for(n_obj, ws[x + 1:])
                    ones.add(at)
                else:
                    at = n_obj - 1 if ref.attach == "prev" else n_obj
                if 0 <= at < len(found):
                    found[at].append(ref)
                elif ref.attach == "one":
                    reading.reference_error = (f"{ref.words!r} is said of 'one' (or of no noun), which stands for no object "
                                               "named in the message: name it (e.g. 'the soda can on the left')")
                else:
                    reading.reference_error = f"{ref.words!r} says which one of an object, but it follows no object"
        ws = [w for w in ws if not w.startswith("\x00")]
        if n_obj == 1 and len(reading.objects) == 2:  # the words between the two objects hold the relation
            reading.relation, reading.relation_words = _relation(ws)
        plain = [w for w in ws if w not in ARTICLES]
        phrase.extend(plain)
        if n_obj == 0:
            lead.extend(plain)
        elif n_obj == len(reading.objects):
            tail.extend(plain)
        else:
            between.extend(plain)
    reading.lead, reading.between, reading.tail = " ".join(lead), " ".join(between), " ".join(tail)
    reading.objects = [_singular(o) if k in ones else o for k, o in enumerate(reading.objects)]
    for o, rs in zip(reading.objects, found):
        ref, why = _combine(o, rs)
        reading.references.append(ref)
        reading.reference_error = reading.reference_error or why
    left_over = [w for w in words if w in REFERENCE_WORDS]
    if left_over and reading.objects and not reading.reference_error:
        reading.reference_error = (f"{left_over[0]!r} reads as part of a reference to an object, but not one of the forms "
                                   "known (e.g. 'the soda can on the left', 'the second soda can from the left', 'the leftmost "
                                   "soda can', 'the biggest soda can', 'the soda can nearest to the bowl', 'the soda can between "
                                   "the bowl and the plate', 'the other soda can')")
    side = _unread_side(words)
    if side and reading.objects and not reading.reference_error:
        reading.reference_error = (f"{side!r} says a side, but not which object it picks (say e.g. 'the soda can on the "
                                   "right', 'the right soda can'; or, to stand it up, 'stand the soda can upright')")
    if reading.relation == "with" and set(phrase) & _GROUP_VERBS:
        reading.relation = "near"  # "group the red brick with the blue brick"
    elif reading.relation == "with" and not (set(phrase) & _FILL_VERBS):
        reading.relation = "other"  # "hit the can with the ball": only "fill Y with X" reverses the objects
    reading.verb_phrase = " ".join(_last_clause(phrase))
    return reading


def _one_stands_for(n_obj: int, after: list[str]) -> int:
    """Which object 'one' with a reference stands for, given the objects said before it (``n_obj``) and
    the words after it in its run: the last object said before ('so there are a few chip bags, grab the
    one on the left'), else the object it opens ('the front one of the pears', 'the one at the back, the
    water bottle'); -1 when neither ('pick the one on the left')."""
    if n_obj:
        return n_obj - 1
    return n_obj if all(w in ARTICLES or w in ("one", "of") or w.startswith("\x00") for w in after) else -1


def _combine(obj: str, refs: list[_Ref]) -> tuple[Reference | None, str | None]:
    """The one reference of an object from what was found around it (an ordinal before it and a side
    after it: 'the second can from the left'), or why there is none."""
    if not refs:
        return None, None
    kinds = [r for r in refs if r.kind is not None]
    ordinals = [r for r in refs if r.kind is None]
    said = " ... ".join(r.words for r in refs)
    if len(kinds) > 1 or len(ordinals) > 1:
        return None, f"{obj!r} has more than one reference ({said}); give one"
    if not kinds:
        return None, f"{said!r} {obj}: counted from where? (e.g. 'the {said} {obj} from the left')"
    ref = kinds[0]
    ordinal = ordinals[0].ordinal if ordinals else ref.ordinal
    if ordinals and ref.kind not in _ORDERED:
        return None, f"{said!r}: an ordinal counts from a side or by size (from the left, ..., biggest), not {ref.kind}"
    return Reference(ref.kind, ordinal, ref.anchors), None


# A sentence that opens with one of these opens with its object ("orange soda can upright, please").
_OBJECT_OPENERS = frozenset(("red", "green", "blue", "yellow", "orange", "purple", "pink", "brown", "black", "white", "gray", "grey",
                             "silver", "gold", "dark", "light", "small", "big", "large", "tall", "short"))


def _repeated(runs: list[tuple[str, list[str]]]) -> list[tuple[str, list[str]]]:
    """A bare noun that ends an earlier object phrase ('... to the brown basket and leave it beside
    the basket') is that object again, read like 'it'."""
    seen: list[list[str]] = []
    out = []
    for k, ws in runs:
        if k == "c" and len(ws) == 1 and any(len(o) > 1 and o[-1] == ws[0] for o in seen):
            out.append(("f", ws))
            continue
        if k == "c":
            seen.append(ws)
        out.append((k, ws))
    return out


def _places(runs: list[tuple[str, list[str]]]) -> list[tuple[str, list[str]]]:
    """An object phrase made only of scene words is a place, not an object. After 'its' it says how
    the object should lie ("on its side", "on its base"): kept in the verb phrase. Otherwise it is
    where ("off the table", "into the air"): dropped with its preposition, it says nothing of the skill."""
    out: list[tuple[str, list[str]]] = []
    for k, ws in runs:
        if k == "c" and all(w in SCENE_WORDS for w in ws) and out:
            before = [w for w in out[-1][1] if w not in ARTICLES]
            if before and before[-1] in ("its", "their"):
                out[-1][1].extend(ws)
                continue
            while out[-1][1] and (out[-1][1][-1] in ARTICLES or (out[-1][1][-1],) in RELATIONS):
                out[-1][1].pop()
            continue
        out.append((k, ws))
    return [(k, ws) for k, ws in out if ws]


def _relation(words: list[str]) -> tuple[str | None, str]:
    """The last relation phrase among ``words`` (longest match first; in "needs to go in" it is "in"),
    as (its kind, its words)."""
    found, i = (None, ""), 0
    while i < len(words):
        for n in (3, 2, 1):
            if tuple(words[i:i + n]) in RELATIONS:
                found, i = (RELATIONS[tuple(words[i:i + n])], " ".join(words[i:i + n])), i + n
                break
        else:
            i += 1
    return found


def _last_clause(phrase: list[str]) -> list[str]:
    """'pick up and put it next to' -> 'put it next to': the last action says where the object ends."""
    for i in range(len(phrase) - 1, -1, -1):
        if phrase[i] in ("and", "then") and i + 1 < len(phrase):
            return phrase[i + 1:]
    return phrase


def _is_statement(phrase: str) -> bool:
    """'should be next to', 'needs to be in', 'has to go in': where the object should end, said with a
    modal or a copula and no verb of its own."""
    words = phrase.split()
    if words and all(w in PARTICLES for w in words):  # no verb at all: "orange peach in the red bowl. now."
        return True
    return bool(words) and bool(set(words) & _MODALS) and all(w in PARTICLES | AUXILIARIES | {"go", "goes", "end"} for w in words)


_MODALS = frozenset(("should", "must", "need", "needs", "has", "have", "be", "belong", "belongs"))


def _bare(phrase: str) -> str:
    """The verb alone: particles, auxiliaries and 'it' dropped ('should go in' -> 'go')."""
    return " ".join(w for w in phrase.split() if w not in _NOT_VERB) or phrase


_NOT_VERB = PARTICLES | AUXILIARIES | {"it", "its", "them"}
# A verb phrase of only these says nothing to do ("so cool!"); "upright", "over", "up" do.
_NOT_A_VERB = AUXILIARIES | PRONOUNS | ARTICLES | frozenset((
    "so", "and", "then", "just", "also", "now", "again", "here", "there", "please", "kindly", "quickly", "slowly", "gently",
    "carefully", "properly"))


@functools.lru_cache(maxsize=1)
def _transfer_phrases() -> tuple[str, ...]:
    """The verbs that carry an object somewhere: those of pick, move_near and place_into, bare."""
    return tuple(dict.fromkeys(_bare(p) for s in ("pick", "move_near", "place_into") for p in CANONICAL[s]))


@functools.cache
def _embedded(phrases: tuple[str, ...]):
    from openmoo.text import TextEncoder

    return TextEncoder.shared().embed(list(phrases))


def _nearest(phrase: str, phrases: tuple[str, ...]) -> tuple[float, str]:
    """The cosine of ``phrase`` to the nearest of ``phrases``, and that phrase."""
    from openmoo.text import TextEncoder

    sims = _embedded(phrases) @ TextEncoder.shared().embed([phrase])[0]
    i = int(sims.argmax())
    return float(sims[i]), phrases[i]


def _templates() -> str:
    return "\n".join(f"  {t:22s} e.g. {EXAMPLES[s]!r}" for s, t in TEMPLATES.items())


def _refuse(text: str, reading: _Reading, why: str, error: type[InstructionError] = InstructionError):
    seen = [f"objects {reading.objects}" if reading.objects else "no objects",
            f"verb phrase {reading.verb_phrase!r}" if reading.verb_phrase else "no verb phrase"]
    if reading.relation_words:
        seen.append(f"relation {reading.relation_words!r}")
    seen += [f"{o!r}: {r.phrase}" for o, r in zip(reading.objects, reading.references) if r is not None]
    raise error(f"instruction {text!r} matches none of the templates and was not understood as free text: {why}. "
                           f"Understood: {', '.join(seen)}. Rephrase, or write one of the templates:\n{_templates()}")


# --- benchmark ----------------------------------------------------------------------------------


@dataclass
class Bench:
    right: list[tuple[str, str]]  # (text, canonical)
    refused: list[tuple[str, str, str]]  # (text, expected, why)
    wrong: list[tuple[str, str, str]]  # (text, expected, got)

    @property
    def total(self) -> int:
        return len(self.right) + len(self.refused) + len(self.wrong)

    @property
    def accuracy(self) -> float:
        return len(self.right) / self.total if self.total else 0.0


def read_phrasings(path: str | Path) -> list[tuple[str, str]]:
    """A phrasings file: ``free text <TAB> expected canonical instruction`` (or REFUSE), '#' comments."""
    rows = []
    for n, line in enumerate(Path(path).read_text(encoding="utf-8").splitlines(), 1):
        if not line.strip() or line.startswith("#"):
            continue
        if line.count("\t") != 1:
            raise ValueError(f"{path}:{n}: expected 'free text<TAB>canonical instruction', got {line!r}")
        free, expected = line.split("\t")
        rows.append((free, expected.strip()))
    return rows


def read_described(expected: str) -> Understood:
    """The inverse of :attr:`Understood.described`, for a phrasings file's expected column: a template
    instruction (:func:`openmoo.instruction.parse`), or the described form with each reference in
    parentheses after its object ('pick soda can (the one on the left)'). Read by patterns, not by the
    parser it is there to score; raises InstructionError where the text is in neither form."""
    if "(" not in expected and ")" not in expected:
        ins = parse(expected)
        return Understood(ins, 1.0, "", ins.verb)
    norm = " ".join(expected.lower().split())
    for skill, template in TEMPLATES.items():
        m = _described_pattern(template).match(norm)
        if m is None:
            continue
        n = template.count("{")
        objects = tuple(m[f"o{i}"].strip() for i in range(n))
        refs = tuple(None if m[f"r{i}"] is None else read_reference(m[f"r{i}"]) for i in range(n))
        if n == 2 and objects[0] == objects[1] and all(refs):  # "move can (the one on the left) near can (the other one)"
            ins = Instruction(skill, template, objects)
        else:
            ins = make(skill, *objects)
        u = Understood(ins, 1.0, "", template, refs)
        if u.described != norm:
            raise InstructionError(f"reads back as {u.described!r}; write the described form exactly so")
        return u
    raise InstructionError("matches none of the templates, with each reference in parentheses after its object "
                           "(e.g. 'pick soda can (the one on the left)')")


def _described_pattern(template: str) -> re.Pattern:
    pat = re.escape(template)
    for i in range(template.count("{")):
        pat = pat.replace(re.escape(f"{{{i}}}"), rf"(?P<o{i}>[^()]+?)(?: \((?P<r{i}>[^()]*)\))?")
    return re.compile(rf"^{pat}$")


def read_reference(phrase: str) -> Reference:
    """The :class:`Reference` whose ``phrase`` is this ('the one on the left', 'the second one from the
    left', 'the one nearest to the bowl'): the inverse of Reference.phrase, found by trying every kind."""
    p = " ".join(phrase.lower().split())
    for kind in REFERENCE_KINDS:
        for ordinal in range(1, 6):
            for n_anchors in range(3):
                try:
                    shape = Reference(kind, ordinal, tuple(f"\x00{i}" for i in range(n_anchors))).phrase
                except ValueError:  # not a valid combination
                    continue
                pat = re.escape(shape)
                for i in range(n_anchors):
                    pat = pat.replace(re.escape(f"\x00{i}"), "(.+?)")
                m = re.fullmatch(pat, p)
                if m:
                    return Reference(kind, ordinal, tuple(g.strip() for g in m.groups()))
    raise InstructionError(f"({phrase}) is not a reference as the parser writes it: e.g. (the one on the left), (the second one "
                           "from the left), (the one nearest to the bowl), (the one between the bowl and the mug)")


def same_reading(a: Understood, b: Understood) -> bool:
    """The same skill, objects and references ('between' anchors in either order)."""
    def key(r: Reference | None):
        return None if r is None else (r.kind, r.ordinal, tuple(sorted(r.anchors)) if r.kind == "between" else r.anchors)

    return (a.skill, a.objects) == (b.skill, b.objects) and [key(r) for r in a.references] == [key(r) for r in b.references]


def benchmark(path: str | Path, threshold: float = THRESHOLD, margin: float = MARGIN, read=None) -> Bench:
    """Right = the expected skill, objects and references (or a refusal where REFUSE is expected).
    ``read(text, threshold, margin)`` reads each line (default :func:`understand`): a caller that knows
    the catalog scores its reading (``python -m openmoo.catalog_nouns --bench``), this module knowing none."""
    read = read or understand
    b = Bench([], [], [])
    for free, expected in read_phrasings(path):
        want = None if expected == "REFUSE" else read_described(expected)
        try:
            got = read(free, threshold, margin)
        except InstructionError as e:
            if want is None:
                b.right.append((free, expected))
            else:
                b.refused.append((free, expected, str(e).split(". Rephrase")[0]))
            continue
        if want is not None and same_reading(got, want):
            b.right.append((free, got.described))
        else:
            b.wrong.append((free, expected, got.described))
    return b


def format_bench(b: Bench, path: str | Path) -> str:
    head = (f"{path}: {len(b.right)}/{b.total} right ({100 * b.accuracy:.1f} %), {len(b.refused)} refused, "
            f"{len(b.wrong)} wrong (threshold {THRESHOLD}, margin {MARGIN})")
    lines = [head]
    lines += [f"  refused: {t!r} (expected {e!r}): {why.split(': ', 1)[-1]}" for t, e, why in b.refused]
    lines += [f"  WRONG:   {t!r} -> {g!r} (expected {e!r})" for t, e, g in b.wrong]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m openmoo.freeform", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("text", nargs="*", help="instructions to read, one per argument")
    p.add_argument("--bench", metavar="TSV", help="score a phrasings file (free text<TAB>canonical instruction)")
    args = p.parse_args(argv)
    if args.bench:
        print(format_bench(benchmark(args.bench), args.bench))
    return print_readings(args.text, understand)


def print_readings(texts: list[str], read) -> int:
    """Print ``read(text)`` for each text, or why it was refused; 2 if any was, else 0 (the CLIs' exit code)."""
    code = 0
    for t in texts:
        try:
            print(read(t))
        except InstructionError as e:
            print(f"refused: {e}")
            code = 2
    return code


if __name__ == "__main__":
    sys.exit(main())
