"""The five instruction templates, parsing and formatting, and the detector prompt form.

    >>> parse("move yellow banana near blue plastic bowl")
    Instruction(skill='move_near', verb='move {0} near {1}', objects=('yellow banana', 'blue plastic bowl'))

The policy only ever sees ``verb`` (objects removed); object identity reaches it through the mask.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

TEMPLATES: dict[str, str] = {
    "pick": "pick {0}",
    "move_near": "move {0} near {1}",
    "knock_over": "knock {0} over",
    "place_upright": "place {0} upright",
    "place_into": "place {0} into {1}",
}

EXAMPLES: dict[str, str] = {
    "pick": "pick purple eggplant",
    "move_near": "move yellow banana near blue plastic bowl",
    "knock_over": "knock red soda can over",
    "place_upright": "place green water bottle upright",
    "place_into": "place red apple into white bowl",
}


def _regex(template: str) -> re.Pattern:
    pattern = re.escape(template).replace(r"\{0\}", r"(?P<a>.+?)").replace(r"\{1\}", r"(?P<b>.+?)")
    return re.compile(rf"^{pattern}$")


_PATTERNS = {skill: _regex(t) for skill, t in TEMPLATES.items()}


@dataclass(frozen=True)
class Instruction:
    skill: str
    verb: str  # the template with placeholders: what the MOO policy's language input sees
    objects: tuple[str, ...]

    @property
    def text(self) -> str:
        return self.verb.format(*self.objects)


class InstructionError(ValueError):
    pass


def _templates() -> str:
    return "\n".join(f"  {t:22s} e.g. {EXAMPLES[s]!r}" for s, t in TEMPLATES.items())


def _check_objects(skill: str, objects: tuple[str, ...], text: str) -> None:
    """Two-object skills need two different objects: 'move X near X' would build X twice."""
    if len(objects) == 2 and objects[0] == objects[1]:
        raise InstructionError(f"instruction {text!r} names {objects[0]!r} twice: the two objects of {skill} must differ, "
                               f"e.g. {EXAMPLES[skill]!r}")


def parse(text: str) -> Instruction:
    """Split an instruction into its template and object descriptions."""
    if not isinstance(text, str) or not text.strip():
        raise InstructionError(f"empty instruction {text!r}; write one of the templates:\n{_templates()}")
    norm = " ".join(text.strip().lower().split())
    norm = re.sub(r"^(pick up|pick)\b", "pick", norm)
    norm = re.sub(r"\b(the|a|an) ", "", norm) if norm else norm
    for skill, pat in _PATTERNS.items():
        m = pat.match(norm)
        if m:
            objs = tuple(g.strip() for g in (m.groupdict().get("a"), m.groupdict().get("b")) if g)
            _check_objects(skill, objs, text)
            return Instruction(skill, TEMPLATES[skill], objs)
    raise InstructionError(f"instruction {text!r} matches none of the templates:\n{_templates()}")


def make(skill: str, *objects: str) -> Instruction:
    if skill not in TEMPLATES:
        raise InstructionError(f"unknown skill {skill!r}; valid skills: {', '.join(TEMPLATES)}")
    n = TEMPLATES[skill].count("{")
    if len(objects) != n:
        raise InstructionError(f"{skill} takes {n} object(s), got {len(objects)}")
    if not all(isinstance(o, str) and o.strip() for o in objects):
        raise InstructionError(f"{skill}: every object must be a non-empty description, got {objects!r}")
    _check_objects(skill, tuple(objects), TEMPLATES[skill].format(*objects))
    return Instruction(skill, TEMPLATES[skill], tuple(objects))


def detector_prompt(description: str) -> str:
    """The paper's prompt form for text queries."""
    return f"An image of a {description}"
