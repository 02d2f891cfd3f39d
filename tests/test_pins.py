"""The default robot's figures do not move: demo, both transitions and an env episode, bit for bit."""

import json

import pytest

import pins


@pytest.fixture(scope="module")
def pinned():
    return json.loads(pins.PINS.read_text())


@pytest.mark.parametrize("name", ["demo", "transition_biped", "transition_quad", "env_episode"])
def test_default_robot_figures_are_pinned(name, pinned):
    compute = {"demo": pins.demo_pin, "transition_biped": lambda: pins.transition_pin("biped"),
               "transition_quad": lambda: pins.transition_pin("quad"), "env_episode": pins.env_pin}[name]
    assert compute() == pinned[name]
