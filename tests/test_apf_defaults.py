"""APF defaults: the fallback values exist once (manip_planner.robot.apf_defaults); robot files override them."""

from __future__ import annotations

import dataclasses
import tomllib
from pathlib import Path

import pytest

from manip_planner.robot.apf_defaults import FALLBACK, APFDefaults
from manip_planner.robot.loader import load_description, load_robot
from manip_planner.spaces.arm import ArmSpace
from manip_planner.spaces.arm_field import ArmAPF

REPO = Path(__file__).resolve().parents[1]
NUMBERS = ("influence_radius", "attraction_gain", "repulsion_gain", "task_weight", "orientation_scale")


@pytest.mark.parametrize("name", ["panda", "ur5"])
def test_a_robot_gets_its_file_s_values_and_the_fallback_for_the_rest(name):
    table = tomllib.loads((REPO / "robots" / f"{name}.toml").read_text())["apf"]
    apf = load_description(name).apf
    for key in NUMBERS:
        assert getattr(apf, key) == table.get(key, getattr(FALLBACK, key)), key


def test_the_tuned_gains_are_the_robots_own():
    assert load_description("panda").apf.repulsion_gain == 0.5
    assert load_description("ur5").apf.repulsion_gain == 0.25


def test_a_file_without_an_apf_table_gets_exactly_the_fallback(tmp_path):
    text = (REPO / "robots" / "panda.toml").read_text()
    head, rest = text.split("\n[apf]\n", 1)
    tail = rest[rest.index("[configurations]"):]
    path = tmp_path / "panda.toml"
    path.write_text(head + tail)
    assert load_description(path).apf == APFDefaults()
    assert FALLBACK == APFDefaults()


def test_the_arm_apf_settings_default_to_the_fallback_and_a_space_to_its_robot():
    assert (ArmAPF().task_weight, ArmAPF().orientation_scale) == (FALLBACK.task_weight, FALLBACK.orientation_scale)
    space = ArmSpace(load_robot("panda"), _empty())
    d = load_description("panda").apf
    assert space.default_apf_params().repulsion_gain == d.repulsion_gain == 0.5
    assert space.default_apf_params().influence_radius == d.influence_radius == FALLBACK.influence_radius
    assert space.apf.task_weight == d.task_weight and space.apf.orientation_scale == d.orientation_scale


def test_the_fallback_numbers_are_written_nowhere_else():
    """The literal fallback values appear in no other APF definition of the package."""
    fields = {f.name for f in dataclasses.fields(APFDefaults)} - {"links"}
    for rel in ("manip_planner/robot/loader.py", "manip_planner/spaces/arm_field.py", "manip_planner/spaces/arm.py"):
        src = (REPO / rel).read_text()
        for key in fields:
            for literal in (f"{key}: float = {getattr(FALLBACK, key)}", f'"{key}", {getattr(FALLBACK, key)}'):
                assert literal not in src, (rel, literal)


def _empty():
    from manip_planner.scene.scene import Scene

    return Scene("empty")
