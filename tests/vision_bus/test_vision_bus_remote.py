"""RemoteVision: the vision queries answered from objects messages (LocalBus and a zenoh pair), malformed
messages, and the service provider."""

from __future__ import annotations

import logging
import time
import uuid

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from bt_runtime.bus import messages
from bt_runtime.bus.session import Bus, BusConfig, LocalBus
from bt_runtime.core.backend import Backend
from perception import GlossaryError, TrackedObject, VisionError, load_glossary
from perception.remote import RemoteVision, provide
from tests.bus.bus_fakes import free_port, loopback


class Clock:
    def __init__(self, t: float = 100.0):
        self.t = t

    def __call__(self) -> float:
        return self.t


def record(name: str, position, timestamp: float, yaw: float = 0.3, **kw) -> dict:
    glossary = load_glossary()
    obj = TrackedObject(name, glossary.get(name).tag_id, np.array(position, float), yaw, timestamp, 0.9,
                        np.array(position, float) + [0.0, 0.0, 0.01], observations=4, camera="wrist_cam", **kw)
    return obj.to_dict()


def objects_message(time_: float, *records: dict, unknown=()) -> dict:
    return messages.message("objects", time=time_, frame="base", objects=list(records), unknown_ids=list(unknown))


@pytest.fixture()
def remote():
    bus = LocalBus()
    clock = Clock()
    vision = RemoteVision(bus, clock=clock)
    yield bus, clock, vision
    vision.close()


def test_locate_and_visible_follow_the_latest_objects_message(remote):
    bus, clock, vision = remote
    with pytest.raises(VisionError, match="red_cube .tag 1. has not been seen: no objects message on "
                                          "cobot/xarm6/vision/objects yet"):
        vision.locate("red_cube")
    # the publisher's clock is its own (sim time 7.0): only differences of its times matter
    bus.put(bus.keys.vision_objects, objects_message(7.0, record("red_cube", [0.3, -0.15, 0.02], 6.9),
                                                     record("tray", [0.49, -0.13, 0.005], 6.2), unknown=[42]))
    red = vision.locate("red_cube", max_age=0.5)
    assert red.position.tolist() == [0.3, -0.15, 0.02] and red.grasp_position[2] == pytest.approx(0.03)
    assert red.quaternion == pytest.approx(Rotation.from_euler("z", 0.3).as_quat())
    assert red.age(vision.now()) == pytest.approx(0.1) and red.tag_id == 1 and red.camera == "wrist_cam"
    assert vision.visible("red_cube", 0.5) and not vision.visible("tray", 0.5)  # the tray was seen 0.8 s before
    assert [o.name for o in vision.objects(0.5)] == ["red_cube"] and len(vision.objects()) == 2
    assert vision.unknown_ids == [42]
    with pytest.raises(VisionError, match="tray .tag 11. last seen 0.80 s ago .limit 0.50 s.$"):
        vision.locate("tray", 0.5)
    with pytest.raises(VisionError, match="blue_cube .tag 3. has not been seen$"):
        vision.locate("blue_cube")
    with pytest.raises(GlossaryError, match="unknown object 'purple_cube'"):
        vision.visible("purple_cube")

    clock.t += 1.0  # the publisher falls silent: every sighting ages
    assert not vision.visible("red_cube") and vision.objects(0.5) == []
    with pytest.raises(VisionError, match=r"last seen 1.10 s ago \(limit 1.00 s\) \(vision silent for 1.00 s\)"):
        vision.locate("red_cube")


def test_each_message_replaces_the_objects_and_ambiguity_is_an_error(remote):
    bus, clock, vision = remote
    bus.put(bus.keys.vision_objects, objects_message(1.0, record("red_cube", [0.3, 0.0, 0.02], 1.0)))
    bus.put(bus.keys.vision_objects, objects_message(
        1.1, record("green_cube", [0.4, 0.0, 0.02], 1.1),
        record("red_cube", [0.3, 0.0, 0.02], 1.1, ambiguous=True,
               candidates=[np.array([0.3, 0.0, 0.02]), np.array([0.2, 0.1, 0.02])])))
    assert {o.name for o in vision.objects()} == {"red_cube", "green_cube"}
    with pytest.raises(VisionError, match="red_cube: tag 1 seen at 2 places .*not averaged"):
        vision.locate("red_cube")
    assert not vision.visible("red_cube") and vision.visible("green_cube")
    bus.put(bus.keys.vision_objects, objects_message(1.2))
    assert vision.objects() == []


@pytest.mark.parametrize("payload, warning", [
    (b"not json", "ignored a malformed message on {key}: not JSON"),
    ({"v": 1, "kind": "objects", "time": 1.0, "objects": [{"name": "red_cube", "position": [0, 0],
                                                             "quaternion": [0, 0, 0, 1]}]},
     "field 'objects' must be a list of objects"),
    ({"v": 1, "kind": "objects", "time": 1.0, "objects": [{"name": "red_cube", "position": [0.3, 0, 0.02],
                                                             "quaternion": [0, 0, 0, 1]}]},
     "ignored a malformed objects message on {key}: an object has no field 'timestamp'"),
    ("yaw-nan", "NaN is not a JSON number"),  # refused by messages.decode before the vision checks
])
def test_malformed_objects_messages_are_ignored_with_a_warning(payload, warning, caplog):
    bus = LocalBus(BusConfig(prefix=f"test/{uuid.uuid4().hex}"))  # the bus warns once per key every 5 s
    vision = RemoteVision(bus, clock=Clock())
    bus.put(bus.keys.vision_objects, objects_message(1.0, record("red_cube", [0.3, 0.0, 0.02], 1.0)))
    if payload == "yaw-nan":
        bad = objects_message(2.0, record("red_cube", [0.5, 0.0, 0.02], 2.0))
        bad["objects"][0]["yaw"] = float("nan")
        payload = messages.encode(bad).replace(b'"yaw":null', b'"yaw":NaN')
    with caplog.at_level(logging.WARNING):
        bus.put(bus.keys.vision_objects, payload if isinstance(payload, bytes) else messages.encode(payload))
    assert warning.format(key=bus.keys.vision_objects) in caplog.text
    assert vision.locate("red_cube").position.tolist() == [0.3, 0.0, 0.02]  # the last good message still holds


def test_the_provider_adds_remote_vision_only_to_a_bus_backend_without_a_camera():
    bus = LocalBus()
    backend = Backend(services={"bus": bus, "robot": object()})
    provide(backend, {})
    assert isinstance(backend.services["vision"], RemoteVision) and "red_cube" in backend.services["glossary"]
    assert backend.services["vision"].glossary is backend.services["glossary"]
    own = object()
    for services in ({"bus": bus, "sim": object()}, {"bus": bus, "vision": own}, {"robot": object()}):
        backend = Backend(services=dict(services))
        provide(backend, {})
        assert backend.services.get("vision", None) in (None, own) and "glossary" not in backend.services


def test_remote_vision_over_zenoh():
    port = free_port()
    with Bus(loopback(listen=[port])) as publisher, Bus(loopback(connect=[port])) as subscriber:
        vision = RemoteVision(subscriber)
        end = time.monotonic() + 10
        while not vision.visible("blue_cube") and time.monotonic() < end:
            publisher.put(publisher.keys.vision_objects,
                          objects_message(50.0, record("blue_cube", [0.31, -0.29, 0.02], 49.95)))
            time.sleep(0.05)
        blue = vision.locate("blue_cube", 0.5)
        assert blue.position.tolist() == [0.31, -0.29, 0.02] and 0.05 <= blue.age(vision.now()) < 0.5
        vision.close()
