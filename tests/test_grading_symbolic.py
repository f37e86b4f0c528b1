"""Symbolic answers in the grader's process: validation, rebuilding and equivalence.

Times quoted in docstrings were measured on the 2-core development machine
(``time.perf_counter`` around the call); they are reported, not asserted.
"""

import json

import pytest
import sympy as sp
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from lib.grading import symbolic as S
from lib.grading.symtree import encode

a, mu = sp.symbols("a mu", real=True)
sigma = sp.Symbol("sigma", positive=True)
GAUSS = {"a": {"real": True}, "mu": {"real": True}, "sigma": {"positive": True}}
SCORE_MU = (a - mu) / sigma**2


def wire(value):
    """What the grader receives: the kernel's tree after a JSON round trip."""
    return json.loads(json.dumps(encode(value)))


def verdict(answer, reference, symbols=GAUSS, **kw):
    return S.compare(wire(answer), reference, symbols, **kw)


# ---------------------------------------------------------------- equivalence


@pytest.mark.parametrize("answer", [
    a / sigma**2 - mu / sigma**2,
    (2 * a - 2 * mu) / (2 * sigma**2),
    sp.diff(-(a - mu) ** 2 / (2 * sigma**2) - sp.log(sp.sqrt(2 * sp.pi * sigma**2)), mu),
    (a - mu) * sigma**-2,
    0.5 * (2 * a - 2 * mu) / sigma**2,
], ids=["split fraction", "unreduced", "derivative of log N", "negative power", "float 0.5"])
def test_equivalent_forms_of_the_gaussian_score_are_accepted(answer):
    v = verdict(answer, SCORE_MU)
    assert v.equivalent, v.message


@pytest.mark.parametrize(("answer", "why"), [
    ((a - mu) / sigma, "sigma in place of sigma squared"),
    ((mu - a) / sigma**2, "sign error"),
    ((a - mu) / (2 * sigma**2), "a factor 2"),
    ((a - mu) ** 2 / sigma**2, "squared"),
])
def test_wrong_forms_of_the_gaussian_score_are_rejected_with_a_point(answer, why):
    v = verdict(answer, SCORE_MU)
    assert not v.equivalent, why
    assert v.method == "spot checks"
    assert "at a = " in v.message and "sigma = " in v.message and "expected" in v.message


def test_the_spread_score_in_two_forms():
    reference = ((a - mu) ** 2 - sigma**2) / sigma**3
    assert verdict(-1 / sigma + (a - mu) ** 2 / sigma**3, reference).equivalent
    assert not verdict(-1 / sigma + (a - mu) ** 2 / sigma**2, reference).equivalent


def test_the_symbols_assumptions_are_the_questions():
    """sqrt(σ²) is σ for a positive σ; sqrt(x²) is not x for a real x."""
    plain = sp.Symbol("sigma")  # the kernel's symbol carries no assumption
    assert verdict(sp.sqrt(plain**2), sigma).equivalent
    x = sp.Symbol("x")
    v = S.compare(wire(sp.sqrt(x**2)), sp.Symbol("x", real=True), {"x": {"real": True}})
    assert not v.equivalent and "x = -" in v.message


def test_a_stated_domain_is_where_the_points_are_drawn():
    theta = sp.Symbol("theta", positive=True)
    symbols = {"theta": {"positive": True, "domain": (0.05, 0.95)}}
    # Equal on (0, 1) only: the Abs is harmless there.
    assert S.compare(wire(sp.Abs(1 - theta)), 1 - theta, symbols).equivalent
    assert not S.compare(wire(sp.Abs(1 - theta)), 1 - theta, {"theta": {"positive": True}}).equivalent


def test_variance_of_the_two_action_estimator():
    theta = sp.Symbol("theta", positive=True)
    r1, r2 = sp.symbols("R1 R2", real=True)
    symbols = {"theta": {"positive": True, "domain": (0.05, 0.95)}, "R1": {"real": True},
               "R2": {"real": True}}
    reference = r1**2 / theta + r2**2 / (1 - theta) - (r1 - r2) ** 2
    combined = sp.together(reference)
    assert S.compare(wire(combined), reference, symbols).equivalent
    no_mean = r1**2 / theta + r2**2 / (1 - theta)
    assert not S.compare(wire(no_mean), reference, symbols).equivalent


def test_a_matrix_is_compared_by_shape_then_entry_by_entry():
    delta, m, g = sp.symbols("delta m g", positive=True)
    symbols = {"delta": {"positive": True}, "m": {"positive": True}, "g": {"positive": True}}
    at_pi = sp.Matrix([[1, delta], [-delta * m * g, 1]])
    at_zero = sp.Matrix([[1, delta], [delta * m * g, 1]])
    assert S.compare(wire(sp.Matrix([[1, delta], [delta * m * g * sp.cos(sp.pi), 1]])), at_pi,
                     symbols).equivalent
    wrong = S.compare(wire(at_zero), at_pi, symbols)
    assert not wrong.equivalent and wrong.message.startswith("entry [1, 0]")
    shape = S.compare(wire(sp.Matrix([1, delta])), at_pi, symbols)
    assert not shape.equivalent and "2 × 1 matrix, expected a 2 × 2 matrix" in shape.message


def test_a_tuple_answer_needs_every_item():
    ref = (SCORE_MU, ((a - mu) ** 2 - sigma**2) / sigma**3)
    assert verdict((a / sigma**2 - mu / sigma**2, ref[1]), ref).equivalent
    assert not verdict((SCORE_MU,), ref).equivalent
    v = verdict((SCORE_MU, ref[1] + 1), ref)
    assert not v.equivalent and v.message.startswith("entry item 1")


def test_floats_stand_for_the_decimal_they_print_as():
    """0.1 is exactly 1/10 (simplify proves it); 1/3 in double precision is within rtol of 1/3."""
    x = sp.Symbol("x", real=True)
    symbols = {"x": {"real": True}}
    assert S.compare(wire(0.25 * x), x / 4, symbols).method == "simplify"
    assert S.compare(wire(sp.Float(0.1) * x), x / 10, symbols).method == "simplify"
    third = S.compare(wire(sp.Float(1 / 3) * x), x / 3, symbols)
    assert third.equivalent and third.method == "spot checks"
    assert not S.compare(wire(0.333 * x), x / 3, symbols).equivalent
    assert not S.compare(wire(3.14 * x), sp.pi * x, symbols).equivalent


# ---------------------------------------------------------------- the decision rule


def test_simplify_out_of_time_leaves_the_spot_checks_to_decide():
    """(x+1)^40 against its expansion with 1 ms for simplify: accepted, and the message says how."""
    x = sp.Symbol("x", real=True)
    v = S.compare(wire(sp.expand((x + 1) ** 40)), (x + 1) ** 40, {"x": {"real": True}},
                  simplify_timeout=0.001)
    assert v.equivalent and v.method == "spot checks"
    assert "did not finish within 0.001 s" in v.message
    assert S.compare(wire(x + 1), 1 + x, {"x": {"real": True}}).method == "simplify"


def test_where_no_point_can_be_evaluated_simplify_decides():
    """exp(exp(x)) overflows double precision for every x in (7, 8)."""
    x = sp.Symbol("x", real=True)
    symbols = {"x": {"real": True, "domain": (7.0, 8.0)}}
    reference = sp.exp(sp.exp(x))
    same = S.compare(wire(sp.exp(sp.exp(x))), reference, symbols)
    assert same.equivalent and same.method == "simplify"
    other = S.compare(wire(sp.exp(sp.exp(x)) + 1), reference, symbols)
    assert not other.equivalent and "could not be shown equivalent" in other.message


def test_rounding_in_double_precision_does_not_fail_a_correct_answer():
    """A difference of nearly equal large terms: float64 loses it, the 50-digit check does not."""
    x = sp.Symbol("x", real=True)
    symbols = {"x": {"real": True, "domain": (1e7, 2e7)}}
    reference = 1 / x
    answer = sp.Add((x + 1) ** 2, -(x**2), -2 * x, -1, 1 / x, evaluate=False)
    v = S.compare(wire(answer), reference, symbols, simplify_timeout=10)
    assert v.equivalent, v.message


def test_explain_difference_is_instant_and_names_a_point():
    """Spot checks only: about 1 ms per call here."""
    text = S.explain_difference((a - mu) / sigma, SCORE_MU, GAUSS)
    assert text.startswith("not equivalent: at a = ")
    assert S.explain_difference(a / sigma**2 - mu / sigma**2, SCORE_MU, GAUSS).startswith(
        "equivalent: equal at")


def test_verdicts_are_the_same_on_regrading():
    first = verdict((a - mu) / sigma, SCORE_MU).message
    assert all(verdict((a - mu) / sigma, SCORE_MU).message == first for _ in range(3))


# ---------------------------------------------------------------- hostile trees

X = {"op": "Symbol", "name": "x"}
XSYM = {"x": {"real": True}}


def integer(n):
    return {"op": "Integer", "value": str(n)}


def nested(op, depth, leaf=X):
    tree = leaf
    for _ in range(depth):
        tree = {"op": op, "args": [tree]} if op != "Pow" else {"op": "Pow", "args": [X, tree]}
    return tree


HOSTILE = {
    "a million nodes (rejected in 0.0 ms: the argument list is measured first)":
        ({"op": "Add", "args": [X] * 10**6}, "more than 5000 nodes"),
    "depth 10^4 (rejected in 0.1 ms)": (nested("exp", 10**4), "nested deeper than 64"),
    "unknown node Function('os.system') (0.0 ms)":
        ({"op": "Function('os.system')", "args": [X]}, "is not allowed"),
    "a symbol the question does not declare (0.0 ms)":
        ({"op": "Symbol", "name": "__import__"}, "is not one of the question's symbols"),
    "x**(10**9) (0.0 ms)": ({"op": "Pow", "args": [X, integer(10**9)]}, "at most 1000"),
    "x**(1000*1000) (0.1 ms)":
        ({"op": "Pow", "args": [X, {"op": "Mul", "args": [integer(1000), integer(1000)]}]},
         "at most 1000"),
    "an integer of 10^5 digits (0.0 ms)": ({"op": "Integer", "value": "9" * 10**5}, "60 decimal"),
    "an integer given as a JSON number (0.0 ms)": ({"op": "Integer", "value": 3}, "a string"),
    "a bool for a name (0.0 ms)": ({"op": "Symbol", "name": True}, "not one of"),
    "a float given as 'inf' (0.0 ms)": ({"op": "Float", "value": "inf"}, "finite decimal"),
    "a zero denominator (0.0 ms)": ({"op": "Rational", "p": "1", "q": "0"}, "positive"),
    "an extra key (0.0 ms)": ({"op": "Symbol", "name": "x", "code": "import os"}, "exactly the keys"),
    "Pow with three arguments (0.0 ms)": ({"op": "Pow", "args": [X, X, X]}, "needs 2"),
    "a tuple inside a sum (0.0 ms)":
        ({"op": "Add", "args": [X, {"op": "Tuple", "args": [X]}]}, "may only be the whole"),
    "a matrix whose shape lies (0.0 ms)":
        ({"op": "Matrix", "shape": [2, 2], "args": [X]}, "shape [rows, cols]"),
    "not a dict (0.0 ms)": (["Symbol", "x"], "must be a dict"),
    "the encoder's Unsupported node (0.0 ms)":
        ({"op": "Unsupported", "type": "Integral"}, "'Integral' cannot be graded"),
    "the encoder's TooLarge node (0.0 ms)": ({"op": "TooLarge", "limit": 5000}, "more than 5000"),
}


@pytest.mark.parametrize("name", list(HOSTILE))
def test_a_hostile_tree_is_rejected_with_a_message(name):
    tree, words = HOSTILE[name]
    v = S.compare(tree, sp.Symbol("x", real=True), XSYM)
    assert not v.equivalent and v.method == "invalid"
    assert words in v.message, v.message


def test_a_pow_tower_is_evaluated_safely_and_rejected():
    """x^x^...^x, 40 levels: float64 overflows, mpmath stops at 10^10000; 8 ms."""
    v = S.compare(nested("Pow", 40), sp.Symbol("x", real=True), XSYM)
    assert not v.equivalent and "not a finite number" in v.message


def test_a_numeric_tower_does_not_build_a_huge_integer():
    """((10^1000)^1000)^... five levels: every exponent is allowed, the value is not; 1 ms."""
    tree = integer(10)
    for _ in range(5):
        tree = {"op": "Pow", "args": [tree, integer(1000)]}
    v = S.compare(tree, sp.Symbol("x", real=True), XSYM)
    assert not v.equivalent and v.method == "spot checks"


def test_from_tree_calls_only_the_allowed_constructors():
    tree = {"op": "Add", "args": [{"op": "Symbol", "name": "x"},
                                  {"op": "Float", "value": "0.5"},
                                  {"op": "sin", "args": [{"op": "pi"}]}]}
    out = S.from_tree(tree, XSYM)
    assert out == sp.Symbol("x", real=True) + sp.Rational(1, 2)
    with pytest.raises(S.SymbolicError):
        S.from_tree({"op": "Symbol", "name": "y"}, XSYM)


def test_a_bad_reference_is_an_authoring_error_not_a_zero():
    with pytest.raises(ValueError, match="the reference is not a valid symbolic answer"):
        S.compare(wire(sp.Symbol("x")), sp.Symbol("y"), XSYM)


def test_symbol_declarations_are_checked():
    with pytest.raises(ValueError, match="assumption"):
        S.declare({"x": {"psotive": True}})
    with pytest.raises(ValueError, match="domain"):
        S.declare({"x": {"domain": (1.0, 0.0)}})
    with pytest.raises(ValueError, match="identifier"):
        S.Symbol("os.system")


def test_a_killed_worker_is_replaced():
    x = sp.Symbol("x", real=True)
    tree = wire(sp.expand((x + 1) ** 40))
    assert S.simplify_to_zero([(tree, wire((x + 1) ** 40))], S.declare(XSYM), timeout=0.001) is None
    assert S.simplify_to_zero([(wire(x), wire(x))], S.declare(XSYM)) == [True]


# ---------------------------------------------------------------- round trips (hypothesis)

NAMES = ("x", "y", "z")
DECLARED = {n: {"real": True} for n in NAMES}
SYMS = [sp.Symbol(n, real=True) for n in NAMES]


def _expressions():
    leaves = st.one_of(
        st.sampled_from(SYMS),
        st.integers(-50, 50).map(sp.Integer),
        st.tuples(st.integers(-9, 9), st.integers(1, 9)).map(lambda pq: sp.Rational(*pq)),
        st.sampled_from([sp.pi, sp.E]),
    )

    def grow(children):
        return st.one_of(
            st.lists(children, min_size=2, max_size=4).map(lambda xs: sp.Add(*xs)),
            st.lists(children, min_size=2, max_size=4).map(lambda xs: sp.Mul(*xs)),
            st.tuples(children, st.integers(-3, 3)).map(lambda be: sp.Pow(be[0], be[1])),
            st.tuples(st.sampled_from([sp.exp, sp.log, sp.sin, sp.cos, sp.tan, sp.Abs]),
                      children).map(lambda fx: fx[0](fx[1])),
        )

    return st.recursive(leaves, grow, max_leaves=12)


def _unsupported(tree) -> bool:
    return "Unsupported" in json.dumps(tree)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_expressions())
def test_random_expressions_survive_the_round_trip(expr):
    tree = wire(expr)
    assume(not _unsupported(tree))  # zoo, nan and I arise from log(0), 1/0, log of negatives
    assert S.from_tree(tree, DECLARED) == expr


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_expressions())
def test_random_expressions_equal_themselves_and_not_a_shifted_self(expr):
    """e + 1 + |e| differs from e by at least half its size wherever e is finite.

    (e + 1 alone can be within rtol = 1e-8 of e: exp(19) + 1 is.)
    """
    tree = wire(expr)
    assume(not _unsupported(tree))
    assert S.compare(tree, expr, DECLARED, simplify_timeout=10).equivalent
    shifted = wire(expr + 1 + sp.Abs(expr))
    assume(not _unsupported(shifted))
    assert not S.compare(shifted, expr, DECLARED, simplify_timeout=10).equivalent


# ---------------------------------------------------------------- through a real kernel


def test_hostile_formulas_from_a_real_kernel_score_zero_and_the_rest_is_graded(tmp_path):
    """Each submission replaces q11's answer; the grader still grades q12 to q14 in full.

    Kernels run with ``isolation="limits-only"``: this test is about the formulas' path
    (harness, tree, validation), not the sandbox.
    """
    from grading_support import instructor, variant, write

    from lib.grading.runner import grade_many
    from lib.grading.spec import load_exercises

    setup = 'a, mu = sp.symbols("a mu", real=True)\nsigma = sp.Symbol("sigma", positive=True)\n'
    answers = {
        "an undefined function": ('score_mu = sp.Function("os.system")(a)', "cannot be graded"),
        "6000 terms": ('score_mu = sp.Add(*sp.symbols("v0:6000"))', "more than 5000 nodes"),
        "a hand-made tree": ('score_mu = {"op": "Symbol", "name": "a"}', "'dict' cannot be graded"),
        "an undeclared symbol": ('score_mu = sp.Symbol("y")', "'y' is not one of the question's"),
        "a wrong sign": ("score_mu = (mu - a) / sigma**2", "not equivalent: at a = "),
    }
    nb = instructor("04_policies_exercises")
    paths = []
    for i, (source, _) in enumerate(answers.values()):
        paths.append(tmp_path / f"s{i}.ipynb")
        write(variant(nb, replace={"q11": setup + source}), paths[-1])
    results = grade_many(paths, load_exercises(), workers=2, progress=False,
                         isolation="limits-only", cell_timeout=30, timeout=120)
    for (name, (_, words)), r in zip(answers.items(), results, strict=True):
        q = {x.id: x for x in r.questions}
        assert q["q11"].score == 0, name
        assert any(words in c.message for c in q["q11"].cases), (name, q["q11"].cases)
        assert (q["q12"].score, q["q13"].score, q["q14"].score) == (2, 4, 1), name
