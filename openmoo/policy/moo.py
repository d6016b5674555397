"""MOO (Stone et al. 2023): RT-1 with the object mask as a 4th image channel, and only the verb
template ("pick {0}") as language. Object identity reaches the policy only through the mask."""

from openmoo.instruction import Instruction
from openmoo.policy.base import TokenPolicy


class MOOPolicy(TokenPolicy):
    uses_mask = True

    def language_text(self, instruction: Instruction) -> str:
        return instruction.verb
