"""docs/recording.png: a `run --record` recording opened in Rerun's web viewer, offline, in headless Chromium.

    python bench/rerun_view.py [RUN.mcap] [--out docs/recording.png]

Needs `pip install rerun-sdk` (not a dependency of the project). Without RUN.mcap it records
trees/pick_and_place.yaml in MuJoCo (seed 0) first. Rerun reads our JSON-encoded MCAP only as raw
messages, so the script converts the recording to Rerun's types (`to_rrd`: the TCP and objects as
transforms, the planned (blue, wide) and executed (orange, thin) paths as line strips, the wrist camera's JPEGs, joints and gripper
as scalars, the tree's status changes as a text log), serves the viewer from the rerun-sdk wheel on
127.0.0.1 and takes the screenshot at the end of the run.
"""

from __future__ import annotations

import argparse
import base64
import http.server
import json
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests" / "bus"))
import bus_chromium  # noqa: E402
from bus_fakes import free_port  # noqa: E402

PLANNED, EXECUTED = (90, 160, 255), (255, 140, 0)


def to_rrd(mcap_path: Path, rrd_path: Path) -> None:
    """Convert a recording to a Rerun .rrd with a blueprint: 3-D view, camera, joints, the tree's log."""
    import rerun as rr
    import rerun.blueprint as rrb
    from mcap.reader import make_reader

    rec = rr.RecordingStream("bt-runtime", recording_id=mcap_path.stem)
    rec.save(str(rrd_path), default_blueprint=rrb.Blueprint(
        rrb.Horizontal(rrb.Spatial3DView(origin="/world", name="cell (base frame)"),
                       rrb.Vertical(rrb.Spatial2DView(origin="/camera", name="wrist camera"),
                                    rrb.TimeSeriesView(origin="/robot", name="joints (rad)"),
                                    rrb.TextLogView(origin="/tree", name="tree")),
                       column_shares=[3, 2]),
        rrb.BlueprintPanel(state="collapsed"), rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(state="collapsed")))
    rec.log("/world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    nodes: list[dict] = []
    paths = {"/trajectory/planned": 0, "/trajectory/executed": 0}   # each path an entity: all stay drawn
    with open(mcap_path, "rb") as stream:
        for _, channel, message in make_reader(stream).iter_messages():
            msg = json.loads(message.data)
            rec.set_time("time", timestamp=message.log_time * 1e-9)
            topic = channel.topic
            if topic == "/tf":
                child = msg["child_frame_id"]
                t, q = msg["translation"], msg["rotation"]
                rec.log(f"/world/{child}", rr.Transform3D(translation=[t["x"], t["y"], t["z"]],
                                                          quaternion=rr.Quaternion(xyzw=[q[k] for k in "xyzw"])))
                rec.log(f"/world/{child}/axes", rr.TransformAxes3D(0.05 if child == "tcp" else 0.03), static=True)
                if child != "tcp":
                    rec.log(f"/world/{child}/label", rr.Points3D([[0, 0, 0]], radii=0.008, labels=[child],
                                                                  show_labels=True), static=True)
            elif topic in ("/trajectory/planned", "/trajectory/executed"):
                strip = [[p["position"][k] for k in "xyz"] for p in msg["poses"]]
                planned = topic == "/trajectory/planned"
                paths[topic] += 1
                rec.log(f"/world/{'planned' if planned else 'executed'}/{paths[topic]}",
                        rr.LineStrips3D([strip], radii=0.004 if planned else 0.0015,
                                        colors=[PLANNED if planned else EXECUTED]))
            elif topic == "/camera/wrist":
                rec.log("/camera", rr.EncodedImage(contents=base64.b64decode(msg["data"]), media_type="image/jpeg"))
            elif topic == "/robot/joints":
                for name, q in zip(msg["name"], msg["position"], strict=True):
                    rec.log(f"/robot/{name}", rr.Scalars(q))
            elif topic == "/bt/events":
                if msg["ev"] == "start":
                    nodes = msg["nodes"]
                elif msg["ev"] == "status" and msg["to"] in ("SUCCESS", "FAILURE") and nodes:
                    node = nodes[msg["node"]]
                    rec.log("/tree", rr.TextLog(f"{node['name']} ({node['type']}): {msg['to']}",
                                                level="ERROR" if msg["to"] == "FAILURE" else "INFO"))
    rec.flush()
    rec.disconnect()


def below_top_bar(png: bytes) -> bytes:
    """The picture's pixels without its top 40 rows."""
    import io

    from PIL import Image

    image = Image.open(io.BytesIO(png))
    return image.crop((0, 40, *image.size)).tobytes()


class Quiet(http.server.SimpleHTTPRequestHandler):
    """Serves the frame page without a line per request."""

    def log_message(self, *args) -> None:
        pass


def screenshot(rrd_path: Path, out: Path, size=(1600, 900)) -> None:
    """Serve `rrd_path` with Rerun's web viewer on loopback and save what headless Chromium draws."""
    import functools
    import subprocess
    import threading

    import rerun_cli

    grpc, web = free_port(), free_port()
    server = subprocess.Popen([str(Path(rerun_cli.__file__).parent / "rerun"), "--serve-web", "--port", str(grpc),
                               "--web-viewer-port", str(web), "--bind", "127.0.0.1", str(rrd_path)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    # the viewer in a frame of a page of ours: the viewer reloads itself as it starts, which the DevTools
    # session of the tests' Page does not survive
    frame = rrd_path.parent / "index.html"
    viewer = f"http://127.0.0.1:{web}/?url=rerun%2Bhttp://127.0.0.1:{grpc}/proxy&renderer=webgl"
    frame.write_text(f'<body style="margin:0"><iframe src="{viewer}" style="border:0;width:100vw;height:100vh">')
    files = http.server.ThreadingHTTPServer(("127.0.0.1", 0), functools.partial(Quiet, directory=str(rrd_path.parent)))
    threading.Thread(target=files.serve_forever, daemon=True).start()
    # WebGL by SwiftShader: the tests' flags turn the GPU off altogether
    bus_chromium.FLAGS = [f for f in bus_chromium.FLAGS if f != "--disable-gpu"] + [
        "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist"]
    try:
        time.sleep(2.0)   # the viewer's HTTP and gRPC servers up
        with bus_chromium.Page(f"http://127.0.0.1:{files.server_port}/index.html", timeout=60, size=size) as page:
            # the viewer streams the recording in and follows it: done when two pictures 5 s apart agree
            # below the top bar (whose latency figure keeps counting)
            shot, end = b"", time.monotonic() + 180
            while time.monotonic() < end:
                time.sleep(5.0)
                last, shot = shot, page.screenshot()
                if last and below_top_bar(shot) == below_top_bar(last):
                    break
            else:
                raise SystemExit("the viewer kept changing for 3 minutes: no screenshot taken")
            out.write_bytes(shot)
    finally:
        files.shutdown()
        server.terminate()
        server.wait()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("recording", nargs="?", help="a run --record MCAP file (default: record pick_and_place)")
    parser.add_argument("--out", default=str(ROOT / "docs" / "recording.png"))
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        mcap_path = Path(args.recording) if args.recording else Path(tmp) / "pick_and_place.mcap"
        if not args.recording:
            from bt_runtime.cli.main import main as cli

            if cli(["run", str(ROOT / "trees" / "pick_and_place.yaml"), "--seed", "0", "--record", str(mcap_path)]):
                return 1
        rrd_path = Path(tmp) / "run.rrd"
        to_rrd(mcap_path, rrd_path)
        screenshot(rrd_path, Path(args.out))
    print(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
