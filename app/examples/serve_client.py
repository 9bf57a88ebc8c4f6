#!/usr/bin/env python3
"""A minimal client of `ringside serve`: lock-step mode, one left punch at a target in the
character's frame, and the wrist's closest approach to it.

    pip install websockets
    ringside serve model.safetensors --take take.bvh &
    python3 app/examples/serve_client.py ws://127.0.0.1:7878 [x y z]
"""

import json
import math
import sys

from websockets.sync.client import connect


def main():
    url = sys.argv[1] if len(sys.argv) > 1 else "ws://127.0.0.1:7878"
    target = [float(v) for v in sys.argv[2:5]] if len(sys.argv) >= 5 else [0.15, 1.45, 0.55]
    with connect(url) as ws:
        hello = json.loads(ws.recv())
        wrist = hello["wrists"][0]
        ws.send(json.dumps({"cmd": "mode", "lockstep": True}))
        assert json.loads(ws.recv())["mode"] == "lockstep"
        ws.send(json.dumps({"cmd": "punch", "hand": "left", "target": target}))
        world = None
        closest = (math.inf, 0)
        for _ in range(120):
            ws.send(json.dumps({"cmd": "tick"}))
            pose = json.loads(ws.recv())
            if pose["type"] != "pose":
                raise SystemExit(f"server: {pose}")
            if world is None:
                world = pose["punches"][0]
            d = math.dist(pose["joints"][wrist], world)
            if d < closest[0]:
                closest = (d, pose["frame"])
            if pose["punches"][0] is None:
                break
        print(f"closest approach of the left wrist: {closest[0] * 100:.2f} cm at frame {closest[1]}")


if __name__ == "__main__":
    main()
