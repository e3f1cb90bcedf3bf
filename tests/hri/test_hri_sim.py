"""The simulated person: performs the requested action on the MuJoCo cell after its reaction time."""

import random

import pytest
from hri_helpers import build, node
from py_trees.common import Status

from bt_runtime import Runner, UserError
from bt_runtime.core.backend import Backend, make_backend
from bt_runtime.core.clock import SteppedClock
from bt_runtime.hri import channel as hri
from bt_runtime.hri.channel import CONFIRMED, REFUSED, HriChannel
from drivers.sim import human as sim_human
from drivers.sim.human import SimHuman


@pytest.fixture(scope="module")
def sim():
    backend = make_backend("sim", {"seed": 0, "human_delay": 1.0, "human_jitter": 0.2})
    yield backend
    backend.close()


def test_the_person_uncaps_a_bottle_and_confirms(tmp_path, sim):
    cell = sim.services["sim"]
    assert cell.is_capped("bottle_a")
    tree = build(tmp_path, """
        root:
          Sequence:
            children:
              - AskHuman: {name: uncork, prompt: Please uncork bottle_a, action: "uncap:bottle_a", timeout: 10}
              - AskHuman: {name: uncap glass, prompt: Take the lid off the glass, action: "uncap:glass"}
              - AskHuman: {name: cap glass, prompt: Put the lid on the glass, action: "cap:glass"}
        """, sim.services, sim.clock)
    t0 = sim.clock.now()
    result = Runner(tree, rate=50, time_limit=20).run()
    assert result.status == Status.SUCCESS
    assert not cell.is_capped("bottle_a") and cell.is_capped("glass")
    assert 3 * 0.8 <= sim.clock.now() - t0 <= 3 * 1.2 + 0.1  # three reaction times of 1 +- 0.2 s
    assert node(tree, "uncork").feedback_message == "confirmed by simulated person"
    cell.put_cap("bottle_a")
    cell.step(0.5)
    assert cell.is_capped("bottle_a")


def test_the_person_refuses_what_it_cannot_do(tmp_path, sim):
    tree = build(tmp_path, """
        root:
          Fallback:
            memory: true
            children:
              - AskHuman: {name: take, prompt: Take the glass, action: "take:glass"}
              - AskHuman: {name: juggle, prompt: Juggle the cubes, action: "juggle:red_cube"}
              - AskHuman: {name: cube, prompt: Uncap the cube, action: "uncap:red_cube"}
        """, sim.services, sim.clock)
    result = Runner(tree, rate=50, time_limit=20).run()
    assert result.status == Status.FAILURE and result.reason == "finished"
    assert "cannot take glass: the gripper does not hold glass" in node(tree, "take").feedback_message
    assert "does not know how to 'juggle'" in node(tree, "juggle").feedback_message
    assert "'red_cube' has no cap or lid" in node(tree, "cube").feedback_message


def _reaction_times(seed, n=5):
    clock = SteppedClock()
    channel = HriChannel(clock)
    person = SimHuman(None, channel, delay=2.0, jitter=0.5, seed=seed)
    clock.add_stepper(person.step)
    times = []
    for _ in range(n):
        req = channel.request("Ready?", 10)
        start = clock.now()
        while channel.get(req.id).pending:
            clock.wait(0.01)
        assert channel.get(req.id).state == CONFIRMED
        times.append(round(clock.now() - start, 2))
    return times


def test_reaction_times_are_seeded():
    times = _reaction_times(7)
    assert times == _reaction_times(7) != _reaction_times(8)
    assert all(1.5 <= t <= 2.52 for t in times) and len(set(times)) > 1


def test_a_reaction_time_is_drawn_once_per_request():
    # a request pending over many steps draws one reaction time, not one a step: the seeded draws (and a
    # trial's outcome) do not depend on the step size or on how long a request waits
    clock = SteppedClock()
    channel = HriChannel(clock)
    person = SimHuman(None, channel, delay=1.0, jitter=0.5, seed=3)
    clock.add_stepper(person.step)
    for _ in range(3):
        req = channel.request("Ready?", 10)
        while channel.get(req.id).pending:
            clock.wait(0.01)
    expected = random.Random(3)
    for _ in range(3):
        expected.uniform(-0.5, 0.5)
    assert person._rng.getstate() == expected.getstate()


def test_refuse_mode_and_silence():
    clock = SteppedClock()
    channel = HriChannel(clock)
    clock.add_stepper(SimHuman(None, channel, delay=0.1, jitter=0.0, mode="refuse").step)
    req = channel.request("Uncork bottle_a", 5, action="uncap:bottle_a")
    for _ in range(20):
        clock.wait(0.01)
    assert channel.get(req.id).state == REFUSED

    def with_person(options):
        backend = Backend(SteppedClock(), {"sim": None})
        hri.provide(backend, options)
        sim_human.provide(backend, options)
        return backend

    assert with_person({"human": "silent"}).clock._steppers == []  # nobody answers: the timeout path
    with pytest.raises(UserError, match="option human must be one of sim, refuse, silent"):
        with_person({"human": "robot"})
    with pytest.raises(UserError, match="human_delay must be a number"):
        with_person({"human_delay": "soon"})
