"""The perception node types ticked against RemoteVision: what the tree sees is what came over the bus."""

from __future__ import annotations

from py_trees.common import Status
from test_vision_bus_remote import objects_message, record

from bt_runtime import Runner, load_tree
from bt_runtime.bus.session import LocalBus
from bt_runtime.core.context import Context
from perception import load_glossary
from perception.remote import RemoteVision

TREE = """\
version: 1
name: look
root:
  Sequence:
    children:
      - DetectObjects: {out: "{seen}", settle: 0.6}
      - LocateObject: {name: locate, object: red_cube, out: "{grasp}", grasp: position, settle: 0.2}
      - ObjectVisible: {object: red_cube}
"""


def red_cube(now: float) -> list[dict]:
    """A fresh red cube (publisher time runs 40 s ahead of the runner's: it does not matter)."""
    return [record("red_cube", [0.3, -0.15, 0.02], now + 40)]


def run(tmp_path, bus: LocalBus, publish_until: float, tree: str = TREE, objects=red_cube, time_limit: float = 5):
    """Run `tree` on a stepped clock; the publisher sends `objects(now)` each tick until `publish_until`."""
    path = tmp_path / "look.yaml"
    path.write_text(tree)
    context = Context()
    vision = RemoteVision(bus, load_glossary(), clock=context.clock.now)
    context.services.update(vision=vision, glossary=vision.glossary)
    loaded = load_tree(path, context=context)

    class Publisher:
        def start(self, tree, context):
            self.tick(tree, 0, 0.0)

        def tick(self, tree, ticks, now):
            if now < publish_until:
                bus.put(bus.keys.vision_objects, objects_message(now + 40, *objects(now)))

        def stop(self, tree, status):
            pass
    result = Runner(loaded, rate=50, time_limit=time_limit, observers=[Publisher()]).run()
    vision.close()
    return loaded, result


def test_the_nodes_see_the_objects_from_the_bus(tmp_path):
    tree, result = run(tmp_path, LocalBus(), publish_until=99)
    assert result.status == Status.SUCCESS
    assert tree.blackboard.get("/seen") == ["red_cube"]
    assert tree.blackboard.get("/grasp") == {"position": [0.3, -0.15, 0.03]}


def test_locate_fails_naming_a_silent_vision_process(tmp_path):
    tree, result = run(tmp_path, LocalBus(), publish_until=0.01)  # one message, before the first tick
    assert result.status == Status.FAILURE and tree.blackboard.get("/seen") == []
    (locate,) = [n for n in tree.root.iterate() if n.name == "locate"]
    assert "red_cube (tag 1) last seen" in locate.feedback_message
    assert "(vision silent for" in locate.feedback_message
