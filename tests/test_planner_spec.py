"""The one planner-config parser (manip_planner.planners.spec): keys, old spellings, errors, labels, building."""

from __future__ import annotations

import pytest

from manip_planner.errors import InvalidParameterError, UnknownNameError
from manip_planner.planners import APFSteering, Attraction, StraightSteering
from manip_planner.planners.spec import OURS, PLANNERS, PlannerSpec, parse_our_planner, parse_planner, parse_planners
from manip_planner.spaces.base import APFParams


def test_text_and_table_give_the_same_spec():
    text = parse_planner(
        "apf-rrt-connect(step=0.5,C=2,K=0,R=0.05,attraction=sample_and_goal,goal_weight=0,postprocess=false)"
    )
    table = PlannerSpec.from_settings("apf-rrt-connect", {"step": 0.5, "C": 2, "K": 0.0, "R": 0.05,
                                                          "attraction": Attraction.SAMPLE_AND_GOAL, "goal_weight": 0,
                                                          "postprocess": False})
    assert text == table
    assert text.settings == (("step", 0.5), ("C", 2.0), ("K", 0.0), ("R", 0.05), ("attraction", "sample_and_goal"),
                             ("goal_weight", 0.0), ("postprocess", False))
    assert parse_planner(text.label) == text  # the label parses back to the same spec
    assert text.label.endswith(",postprocess=false)") and not text.postprocess
    assert parse_planner("rrt-connect").label == "rrt-connect" and parse_planner("rrt-connect").postprocess


def test_step_size_is_read_as_the_old_spelling_of_step():
    old = PlannerSpec.from_settings("rrt-connect", {"step_size": 0.2})
    assert old == parse_planner("rrt-connect(step=0.2)") and old.label == "rrt-connect(step=0.2)"
    with pytest.raises(InvalidParameterError, match="step is given twice"):
        PlannerSpec.from_settings("rrt-connect", {"step": 0.2, "step_size": 0.3})


@pytest.mark.parametrize(
    "text, error, words",
    [
        ("prm", UnknownNameError, ["unknown planner 'prm'", ", ".join(sorted(PLANNERS))]),
        ("apf-rrt-connect(Q=1)", UnknownNameError,
         ["unknown apf-rrt-connect setting 'Q'", "C, K, R, attraction, goal_weight, loop, postprocess, step"]),
        ("rrt-connect(C=1)", UnknownNameError, ["unknown rrt-connect setting 'C'", "postprocess, step"]),
        ("ompl-rrtconnect(step=1)", UnknownNameError, ["range, validator"]),
        ("apf-rrt-connect(attraction=magnet)", UnknownNameError, ["attraction mode 'magnet'", "sample_and_goal"]),
        ("ompl-rrtconnect(validator=mine)", UnknownNameError, ["ompl, ours"]),
        ("rrt-connect(step=-1)", InvalidParameterError, ["step must be finite and > 0"]),
        ("rrt-connect(step=nan)", InvalidParameterError, ["step must be finite and > 0"]),
        ("apf-rrt-connect(C=0)", InvalidParameterError, ["C must be finite and > 0"]),
        ("rrt-connect(step=x)", InvalidParameterError, ["step must be a number"]),
        ("rrt-connect(postprocess=maybe)", InvalidParameterError, ["true or false"]),
        ("rrt-connect(step=1", InvalidParameterError, ["malformed planner"]),
        ("rrt-connect(step)", InvalidParameterError, ["must be key=value"]),
        ("rrt-connect(step=1,step=2)", InvalidParameterError, ["given twice"]),
    ],
)
def test_bad_specs_are_typed_errors_naming_the_valid_choices(text, error, words):
    with pytest.raises(error) as info:
        parse_planner(text)
    for w in words:
        assert w in str(info.value)


def test_lists_and_our_planners_only():
    assert [s.label for s in parse_planners("apf-rrt-connect(step=0.5,K=40),rrt-connect")] == \
        ["apf-rrt-connect(step=0.5,K=40.0)", "rrt-connect"]
    with pytest.raises(InvalidParameterError, match="listed twice"):
        parse_planners("rrt-connect,rrt-connect")
    with pytest.raises(InvalidParameterError, match="no planner"):
        parse_planners(" , ")
    with pytest.raises(UnknownNameError, match=", ".join(OURS)):
        parse_our_planner("ompl-rrtconnect")


def test_build_fills_the_gains_not_given_from_the_space(maze):
    base = maze.default_apf_params()
    steer = parse_planner("apf-rrt-connect(step=0.7,K=0.25)").build(maze).steering
    assert isinstance(steer, APFSteering) and steer.step_size == 0.7
    assert steer.params == APFParams(base.attraction_gain, 0.25, base.influence_radius)
    prescribed = APFParams(3.0, 4.0, 5.0)
    assert parse_planner("apf-rrt-connect(C=2)").build(maze, apf=prescribed).steering.params == APFParams(2.0, 4.0, 5.0)
    assert parse_planner("apf-rrt-connect").build().steering.params is None  # the space's, when steering
    assert parse_planner("apf-rrt-connect(C=1,K=2,R=3)").build().steering.params == APFParams(1.0, 2.0, 3.0)
    with pytest.raises(InvalidParameterError, match="planning space"):
        parse_planner("apf-rrt-connect(K=2)").build()
    plain = parse_planner("rrt-connect(step=2)").build(maze)
    assert isinstance(plain.steering, StraightSteering) and plain.steering.step_size == 2.0
    assert plain.name == "rrt-connect(step=2.0)"
    with pytest.raises(InvalidParameterError, match="OMPL"):
        parse_planner("ompl-rrtconnect").build(maze)
    assert parse_planner("rrt-connect(postprocess=false)").pipeline().passes == ()


def test_an_ompl_variant_takes_a_padding_for_the_benchmark():
    from manip_planner.errors import InvalidParameterError, UnknownNameError
    from manip_planner.planners.spec import parse_planner

    spec = parse_planner("ompl-rrtconnect(range=0.6,validator=ours,padding=0)")
    assert spec.get("padding") == 0.0 and parse_planner(spec.label) == spec
    for bad, error in (("ompl-rrtconnect(padding=-0.001)", InvalidParameterError),
                       ("ompl-rrtconnect(padding=0.5)", InvalidParameterError),
                       ("rrt-connect(padding=0)", UnknownNameError)):
        with pytest.raises(error):
            parse_planner(bad)
