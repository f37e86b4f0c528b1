"""The other answers validate tries: single precision, lists, and each question's wrong and right answers."""

import numpy as np
import pytest
from grading_support import PG, TESTS, instructor

from lib.grading.spec import load_exercises
from lib.grading.variants import replace_solutions, solution_cells, trials


def test_each_trial_names_what_each_question_must_score():
    exercise = load_exercises(TESTS)[PG]
    found = {t.label: t for t in trials(instructor(), exercise)}
    assert set(found) == {"single precision", "lists", "wrong answer 1", "wrong answer 2",
                          "right answer 1"}
    assert found["single precision"].expect == {q.id: "full" for q in exercise.questions}
    assert set(found["wrong answer 1"].expect.values()) == {"less"}
    assert found["wrong answer 2"].detail["q9"] == "the sum over k < t instead of k >= t"


def test_a_wrong_answer_replaces_only_its_solution_cell():
    nb = instructor()
    cells = solution_cells(nb)
    out = replace_solutions(nb, {"q9": "def reward_to_go(r, g):\n    return r"})
    assert out.cells[cells["q9"]].source.startswith("def reward_to_go(r, g)")
    assert out.cells[cells["q8"]].source == nb.cells[cells["q8"]].source
    assert nb.cells[cells["q9"]].source != out.cells[cells["q9"]].source  # the original is kept
    with pytest.raises(ValueError, match="no solution cell for q99"):
        replace_solutions(nb, {"q99": "x = 1"})


@pytest.mark.parametrize(("label", "kind"), [("single precision", np.float32), ("lists", list)])
def test_the_conversion_cell_wraps_numeric_answers(label, kind):
    exercise = load_exercises(TESTS)[PG]
    (trial,) = [t for t in trials(instructor(), exercise) if t.label == label]
    namespace = {
        "softmax_grad_log_pi": lambda theta, s, a: np.ones((2, 2)),
        "reinforce_estimate": lambda *args: namespace["softmax_grad_log_pi"](0, 0, 0) * 2.0,
        "two_action_gradient": lambda *args: 0.5,
        "reward_to_go": lambda r, g: np.asarray(r, dtype=float),
    }
    exec(trial.notebook.cells[-1].source, namespace)
    score = namespace["softmax_grad_log_pi"](0, 0, 0)
    outer = namespace["reinforce_estimate"]()
    if kind is list:
        assert isinstance(score, list) and isinstance(outer, list)  # nested calls see arrays
        assert outer == [[2.0, 2.0], [2.0, 2.0]]
    else:
        assert score.dtype == np.float32 and outer.dtype == np.float32
        assert isinstance(namespace["two_action_gradient"](), np.float32)
