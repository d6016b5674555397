"""Free-form English -> one of the five skills and its object descriptions, or a refusal.

    from openmoo.freeform import understand
    u = understand("could you put the red apple in the white bowl?")
    u.text, u.skill, u.objects        # 'place red apple into white bowl', 'place_into', ('red apple', 'white bowl')
    u.verb_phrase, u.matched          # 'put' ~ 'put': the cosine between them is u.confidence (1.0 here)
    understand("sing a song")         # InstructionError: what was understood, why it is refused, the templates

    python -m openmoo.freeform "hand me the tennis ball please"          # understood: pick tennis ball
    python -m openmoo.freeform --bench tests/data/freeform_heldout.tsv   # accuracy, refusals, wrong parses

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
   the whole verb phrase with its particles ("push so it falls", "stand up", "hand me").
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

# Per skill, the canonical verb phrases the encoder compares against (objects left out: the bare
# verb phrase separates synonyms from unrelated verbs far better than "verb it" does).
CANONICAL: dict[str, tuple[str, ...]] = {
    "pick": ("pick up", "pick", "grab", "take", "hand me", "lift", "get", "fetch", "give me", "pass me", "bring me",
             "grasp", "i want"),
    "move_near": ("move near", "put next to", "place beside", "bring to", "set by", "move close to", "slide toward",
                  "push toward", "put near", "place near"),
    "knock_over": ("knock over", "knock down", "push over", "topple", "tip over", "make fall", "push so it falls",
                   "turn over", "lay on its side"),
    "place_upright": ("stand up", "place upright", "set upright", "make stand", "stand upright", "put upright",
                      "turn upright", "make upright", "stand on its base"),
    "place_into": ("put in", "put into", "drop into", "drop in", "place inside", "place in", "goes in", "throw in",
                   "toss into", "fill with"),
}
TWO_OBJECTS = {s for s, t in TEMPLATES.items() if "{1}" in t}

# --- the closed vocabulary: every word here ends an object phrase ---------------------------------
ARTICLES = frozenset((
    "the", "a", "an", "this", "that", "these", "those", "my", "your", "our", "his", "her", "their", "some", "any"
))
PRONOUNS = frozenset(("it", "its", "itself", "them", "they", "me", "us", "i", "you", "him", "one"))
PARTICLES = frozenset((
    "up", "down", "over", "out", "back", "off", "away", "around", "across", "through", "upright", "vertical", "vertically",
    "straight", "right", "side", "way", "again", "and", "then", "so", "until", "till", "please", "kindly", "gently",
    "carefully", "now", "just", "also", "quickly", "slowly", "properly", "there", "here", "for", "of", "at", "to", "into",
    "in", "inside", "within", "near", "nearby", "beside", "besides", "by", "alongside", "adjacent", "next", "close", "closer",
    "nearer", "toward", "towards", "onto", "on", "from", "with", "under", "underneath", "above", "below", "behind", "front",
    "top", "between"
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
    "retrieve", "collect", "leave", "keep", "sit", "rest", "sink"
)


def _inflections(verb: str) -> set[str]:
    """verb, verbs, verbed, verbing ('place' -> placed, placing; 'drop' -> dropped, dropping)."""
    stem = verb.removesuffix("e")
    if len(verb) <= 4 and re.fullmatch(r"[a-z]*[^aeiou][aeiou][^aeiouwxy]", verb):  # drop, grab, tip: doubled
        stem = verb + verb[-1]
    return {verb, verb + ("es" if verb.endswith(("s", "sh", "ch", "x")) else "s"), stem + "ed", stem + "ing"}


VERBS = frozenset(w for v in _VERBS for w in _inflections(v)) | {"took", "taken", "put", "made", "held", "brought",
                                                                 "stood", "fell", "fallen", "thrown", "threw", "laid"}
FUNCTION = ARTICLES | PRONOUNS | PARTICLES | AUXILIARIES | VERBS
# Words that name a place in the scene, not an object to manipulate ("off the table", "on its side").
SCENE_WORDS = frozenset(("table", "air", "floor", "ground", "side", "base", "bottom", "end", "feet", "position", "way"))
# The sentence opens with its object when its first verb is one of these ("the orange goes in the bin").
SUBJECT_VERBS = frozenset((
    "go", "goes", "belong", "belongs", "should", "must", "need", "needs", "has", "have", "is", "are", "be", "will", "would"
))

# Politeness and fillers, removed from the start (repeatedly) or the end of the sentence.
_LEADING = [tuple(p.split()) for p in (
    "i would like you to", "i would like for you to", "i want you to", "i need you to",
    "would you mind", "would you please", "could you please", "can you please", "will you please",
    "could you", "can you", "would you", "will you", "please", "kindly", "hey", "hi", "hello", "ok", "okay", "robot",
    "now", "go and", "just", "and", "then")]
_TRAILING = [tuple(p.split()) for p in ("please", "thanks", "thank you", "for me", "now", "right now", "robot", "kindly")]

RELATIONS: dict[tuple[str, ...], str] = {
    **{tuple(p.split()): "near" for p in (
        "next to", "right next to", "beside", "besides", "by", "near", "near to", "nearer to", "nearer", "close to",
        "closer to", "close by", "alongside", "alongside of", "adjacent to", "toward", "towards", "to", "up to")},
    **{tuple(p.split()): "into" for p in ("in", "into", "inside", "inside of", "within", "in to")},
    ("with",): "with",
    # spatial relations no skill has: a sentence using one is refused, not read as "near"
    **{tuple(p.split()): "other" for p in (
        "on", "onto", "on top of", "in front of", "behind", "under", "underneath", "above", "below", "from",
        "away from", "off", "out of", "across", "around", "between", "at", "over")},
}
RELATION_SKILL = {"near": "move_near", "into": "place_into", "with": "place_into"}
_FILL_VERBS = frozenset(("fill", "fills", "filled", "filling", "load", "loads", "loaded", "loading", "stuff"))


@dataclass(frozen=True)
class Understood:
    """What :func:`understand` read: the canonical instruction and how sure it is."""

    instruction: Instruction
    confidence: float  # cosine of the verb phrase to ``matched``; 1.0 for a canonical template
    verb_phrase: str  # the words that were not objects, as compared ('' for a canonical template)
    matched: str  # the nearest canonical verb phrase, or the template for a canonical instruction

    @property
    def skill(self) -> str:
        return self.instruction.skill

    @property
    def objects(self) -> tuple[str, ...]:
        return self.instruction.objects

    @property
    def text(self) -> str:
        return self.instruction.text

    def __str__(self) -> str:
        how = "template" if not self.verb_phrase else f"{self.verb_phrase!r} ~ {self.matched!r}, confidence {self.confidence:.2f}"
        return f"understood: {self.text} ({how})"


@dataclass
class _Reading:
    """The rules' split of one sentence, kept for the refusal message."""

    objects: list[str] = field(default_factory=list)
    verb_phrase: str = ""
    relation: str | None = None  # near / into / with / other
    relation_words: str = ""


def understand(text: str, threshold: float = THRESHOLD, margin: float = MARGIN) -> Understood:
    """Read ``text`` as one of the five skills with its objects, or raise :class:`InstructionError`."""
    if not isinstance(text, str):
        raise InstructionError(f"instruction must be text, got {type(text).__name__}; write one of the templates:\n{_templates()}")
    canonical = _canonical(text)
    if canonical is not None:
        return Understood(canonical, 1.0, "", canonical.verb)
    reading = _read(text)
    if not reading.objects:
        _refuse(text, reading, "it names no object (say which, e.g. 'the red apple')")
    if len(reading.objects) > 2:
        _refuse(text, reading, f"it names {len(reading.objects)} objects; a skill takes one or two")
    if not reading.verb_phrase:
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
        confidence, matched = _nearest(compared, _transfer_phrases())
    else:
        compared = reading.verb_phrase
        scores = {s: _nearest(compared, phrases) for s, phrases in CANONICAL.items()}
        skill = max(scores, key=lambda s: scores[s][0])
        if scores[skill][0] >= threshold and skill in TWO_OBJECTS:
            _refuse(text, reading, f"{compared!r} reads as {skill} ({scores[skill][1]!r}, {scores[skill][0]:.2f}), "
                                   f"which needs a second object, e.g. {EXAMPLES[skill]!r}")
        runner_up = max((s for s in scores if s != skill), key=lambda s: scores[s][0])
        if scores[skill][0] >= threshold and scores[skill][0] - scores[runner_up][0] < margin:
            _refuse(text, reading, f"{compared!r} is as close to {runner_up} ({scores[runner_up][0]:.2f}) as to "
                                   f"{skill} ({scores[skill][0]:.2f})")
        objects = reading.objects
        confidence, matched = scores[skill]
    if confidence < threshold:
        _refuse(text, reading, f"{compared!r} is not close enough to any way of saying what to do (nearest: {skill} "
                               f"{matched!r} at {confidence:.2f} < threshold {threshold:.2f})")
    try:
        ins = make(skill, *objects)
    except InstructionError as e:  # the same object twice
        raise InstructionError(f"instruction {text!r}, read as {skill} of {', '.join(map(repr, objects))}: {e}") from None
    return Understood(ins, confidence, compared, matched)


def _canonical(text: str) -> Instruction | None:
    """The template parse when the text is one, with plain object descriptions: words, no punctuation,
    none of the closed vocabulary ('pick the brown potato up' fits "pick {0}" with object 'brown
    potato up', and 'Pick the orange peach.' with 'orange peach.': both are free text)."""
    try:
        ins = parse(text)
    except InstructionError:
        return None
    plain = all(re.fullmatch(r"[\w'\u2019-]+( [\w'\u2019-]+)*", o) and not any(w in FUNCTION for w in _words(o))
                for o in ins.objects)
    return ins if plain else None


def _words(text: str) -> list[str]:
    text = text.lower().replace("\u2019", "'")
    for pat, rep in _CONTRACTIONS:
        text = re.sub(pat, rep, text)
    return re.sub(r"[^\w]+", " ", text.replace("'", " ")).split()


_CONTRACTIONS = [(r"\bit's\b", "it is"), (r"\bi'd\b", "i would"), (r"\bi'm\b", "i am"), (r"\blet's\b", "let us"),
                 (r"n't\b", " not"), (r"'ll\b", " will"), (r"'re\b", " are"), (r"'ve\b", " have"), (r"'s\b", "")]


def _strip(words: list[str]) -> list[str]:
    """Politeness and fillers off both ends ("could you please ... for me, thanks")."""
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
    words = _strip(_words(text))
    reading = _Reading()
    if not words:
        return reading
    kinds = ["f" if w in FUNCTION else "c" for w in words]
    # The first word is the verb ("snatch the ball") unless the sentence opens with its object
    # ("the orange goes in the bin", "orange goes in bin"): then the object's run is followed by a
    # subject verb.
    if kinds[0] == "c":
        first_f = next((i for i, k in enumerate(kinds) if k == "f"), len(words))
        rest = words[first_f:]
        if not (rest and rest[0] in SUBJECT_VERBS):
            kinds[0] = "f"
    runs: list[tuple[str, list[str]]] = []
    for w, k in zip(words, kinds):
        if runs and runs[-1][0] == k:
            runs[-1][1].append(w)
        else:
            runs.append((k, [w]))
    runs = _places(runs)
    merged: list[tuple[str, list[str]]] = []
    for k, ws in runs:
        if merged and merged[-1][0] == k:
            merged[-1][1].extend(ws)
        else:
            merged.append((k, list(ws)))
    reading.objects = [" ".join(ws) for k, ws in merged if k == "c"]
    phrase: list[str] = []
    n_obj = 0
    for k, ws in merged:
        if k == "c":
            n_obj += 1
            continue
        if n_obj == 1 and len(reading.objects) == 2:  # the words between the two objects hold the relation
            reading.relation, reading.relation_words = _relation(ws)
        phrase.extend(w for w in ws if w not in ARTICLES)
    if reading.relation == "with" and not (set(phrase) & _FILL_VERBS):
        reading.relation = "other"  # "hit the can with the ball": only "fill Y with X" reverses the objects
    reading.verb_phrase = " ".join(_last_clause(phrase))
    return reading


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


def _bare(phrase: str) -> str:
    """The verb alone: particles, auxiliaries and 'it' dropped ('should go in' -> 'go')."""
    return " ".join(w for w in phrase.split() if w not in _NOT_VERB) or phrase


_NOT_VERB = PARTICLES | AUXILIARIES | {"it", "its", "them"}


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


def _refuse(text: str, reading: _Reading, why: str):
    seen = [f"objects {reading.objects}" if reading.objects else "no objects",
            f"verb phrase {reading.verb_phrase!r}" if reading.verb_phrase else "no verb phrase"]
    if reading.relation_words:
        seen.append(f"relation {reading.relation_words!r}")
    raise InstructionError(f"instruction {text!r} matches none of the templates and was not understood as free text: {why}. "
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


def benchmark(path: str | Path, threshold: float = THRESHOLD, margin: float = MARGIN) -> Bench:
    """Right = the expected skill and objects (or a refusal where REFUSE is expected)."""
    b = Bench([], [], [])
    for free, expected in read_phrasings(path):
        want = None if expected == "REFUSE" else parse(expected)
        try:
            got = understand(free, threshold, margin).instruction
        except InstructionError as e:
            if want is None:
                b.right.append((free, expected))
            else:
                b.refused.append((free, expected, str(e).split(". Rephrase")[0]))
            continue
        if want is not None and (got.skill, got.objects) == (want.skill, want.objects):
            b.right.append((free, got.text))
        else:
            b.wrong.append((free, expected, got.text))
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
    code = 0
    for t in args.text:
        try:
            print(understand(t))
        except InstructionError as e:
            print(f"refused: {e}")
            code = 2
    return code


if __name__ == "__main__":
    sys.exit(main())
