"""A run checks, before its first tick, that its robot backend provides every service its nodes need
(`needs`): a tree that moves, looks or asks on a backend without an arm, a camera or a person's channel
is refused naming the first such node, instead of failing when it is reached."""

from __future__ import annotations

import textwrap

from bt_runtime.cli.main import main

TREE = textwrap.dedent("""\
    version: 2
    name: needs
    root:
      Sequence:
        children:
          - Log: {message: started}
          - Wait: {seconds: 0.1}
          - MoveTo: {pose: {position: [0.3, 0.0, 0.3]}}
          - LocateObject: {object: red_cube, out: "{at}"}
    """)


def test_a_tree_needing_an_arm_and_a_camera_is_refused_on_a_backend_without_them(tmp_path, capsys):
    path = tmp_path / "needs.yaml"
    path.write_text(TREE)
    assert main(["run", str(path), "--robot", "none"]) == 2
    err = capsys.readouterr().err
    assert f"{path}:8:9: MoveTo needs a service 'robot' (an arm: --robot sim, xarm (with --ip) or remote" in err
    assert f"{path}:9:9: LocateObject needs a service 'vision' (a camera: " in err and "BT_RUNTIME_CAMERA" in err
    assert "is not available (the backend provides: glossary, hri, skills)" in err
    assert "started" not in err and "ticks" not in err   # refused before the first tick


def test_a_tree_of_core_nodes_runs_without_a_robot(tmp_path, capsys):
    path = tmp_path / "core.yaml"
    path.write_text("version: 2\nname: core\nroot:\n  Sequence: {children: [{Wait: {seconds: 0.1}}, Success]}\n")
    assert main(["run", str(path), "--robot", "none"]) == 0


def test_service_providers_run_after_the_providers_of_what_they_read_not_in_name_order():
    from bt_runtime.core.backend import provider_order, service_provider

    @service_provider(provides=("vision", "glossary"), requires=("bus", "vision"))
    def remote(backend, options):
        pass

    @service_provider(provides=("vision",), requires=("sim",))
    def camera(backend, options):
        pass

    @service_provider(provides=("hri",))
    def channel(backend, options):
        pass

    @service_provider(requires=("hri", "sim"))
    def person(backend, options):
        pass
    assert provider_order({"a_remote": remote, "b_camera": camera, "c_person": person, "d_hri": channel}) == [
        "b_camera", "d_hri", "a_remote", "c_person"]


def test_providers_that_require_each_other_are_one_clear_error():
    import pytest

    from bt_runtime.core.backend import provider_order, service_provider
    from bt_runtime.util.errors import UserError

    a = service_provider(provides=("x",), requires=("y",))(lambda backend, options: None)
    b = service_provider(provides=("y",), requires=("x",))(lambda backend, options: None)
    with pytest.raises(UserError, match="service providers require each other's services: "):
        provider_order({"a": a, "b": b})


def test_a_provided_service_that_is_not_what_its_declaration_says_is_named():
    import drivers.motion  # noqa: F401  (declares "robot": a drivers.robot.Robot)
    import perception.nodes  # noqa: F401  (declares "vision")
    from bt_runtime.core.context import contract_problems
    from drivers.sim.robot import SimRobot

    class Impostor:
        pass
    problems = contract_problems({"robot": Impostor(), "vision": Impostor(), "other": Impostor()})
    assert problems == ["service 'robot' must be a Robot (an arm: --robot sim, xarm (with --ip) or remote (a "
                        "driver on the bus)), got Impostor", problems[1]]
    assert problems[1].startswith("service 'vision' must be a ObjectQueries (a camera:") and "got Impostor" in problems[1]
    assert contract_problems({"robot": SimRobot.__new__(SimRobot)}) == []


class _EntryPoint:
    def __init__(self, name, target):
        self.name, self.value, self._target = name, f"fake:{name}", target

    def load(self):
        return self._target


def _with_entry_points(monkeypatch, backends, services):
    import bt_runtime.core.backend as core

    groups = {"bt_runtime.backends": backends, "bt_runtime.services": services}
    monkeypatch.setattr(core, "entry_points",
                        lambda group: [_EntryPoint(n, t) for n, t in groups[group].items()])


def test_a_providers_preparation_is_made_before_the_backend_connects_and_handed_to_it(monkeypatch):
    from bt_runtime.core.backend import Backend, make_backend, service_provider

    events = []

    class Page:
        def close(self):
            events.append("page closed")

    def arm(options):
        events.append("arm connected")
        return Backend(services={"arm": object()})

    def prepare(name, options):
        events.append(f"prepared for {name}")
        return Page()

    @service_provider(provides=("page",), prepare=prepare)
    def page(backend, options):
        events.append("provided")
        backend.services["page"] = options["prepared"]

    _with_entry_points(monkeypatch, {"arm": arm}, {"page": page})
    backend = make_backend("arm", {})
    assert events == ["prepared for arm", "arm connected", "provided"]
    backend.close()
    assert events[-1] == "page closed"


def test_a_preparation_is_closed_when_the_backend_cannot_be_made(monkeypatch):
    import pytest

    from bt_runtime.core.backend import make_backend, service_provider
    from bt_runtime.util.errors import UserError

    closed = []

    class Page:
        def close(self):
            closed.append(True)

    def unreachable(options):
        raise UserError("cannot reach the arm")

    provider = service_provider(prepare=lambda name, options: Page())(lambda backend, options: None)
    _with_entry_points(monkeypatch, {"arm": unreachable}, {"page": provider})
    with pytest.raises(UserError, match="cannot reach the arm"):
        make_backend("arm", {})
    assert closed == [True]
    with pytest.raises(UserError, match="unknown robot backend 'arn'"):   # a wrong name: nothing prepared
        make_backend("arn", {})
    assert closed == [True]
