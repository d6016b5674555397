import pytest

from openmoo.instruction import EXAMPLES, TEMPLATES, InstructionError, detector_prompt, make, parse


@pytest.mark.parametrize("skill", list(TEMPLATES))
def test_examples_round_trip(skill):
    ins = parse(EXAMPLES[skill])
    assert ins.skill == skill and ins.verb == TEMPLATES[skill]
    assert ins.text == EXAMPLES[skill]
    assert make(skill, *ins.objects) == ins


def test_parse_splits_objects_and_normalises():
    ins = parse("  Move the yellow banana near  the blue plastic bowl ")
    assert ins.objects == ("yellow banana", "blue plastic bowl")
    assert parse("pick up red soda can").objects == ("red soda can",)


def test_unknown_instruction_lists_templates():
    with pytest.raises(InstructionError, match=r"(?s)pick \{0\}.*place \{0\} into \{1\}"):
        parse("throw the ball")


def test_wrong_number_of_objects():
    with pytest.raises(InstructionError, match="takes 2 object"):
        make("move_near", "banana")


def test_detector_prompt_form():
    assert detector_prompt("red soda can") == "An image of a red soda can"
