"""RT-1 baseline (Brohan et al. 2022): RGB only, conditioned on the full instruction
("pick red soda can"); it must ground the object from language alone."""

from openmoo.instruction import Instruction
from openmoo.policy.base import TokenPolicy


class RT1Policy(TokenPolicy):
    uses_mask = False

    def language_text(self, instruction: Instruction) -> str:
        return instruction.text
