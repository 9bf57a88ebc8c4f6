"""Stepping while punching, through `ringside serve`: how far the boxer gets in 5 s of
stepping at 0.5 m/s when it also punches once a second, per punch strength.

    ringside serve MODEL --take TAKE --port 7878 &
    python3 app/examples/step_and_punch.py ws://127.0.0.1:7878 [STRENGTH ...] [--no-punches]

For each direction (forward, backward) and each punch strength (default 0.5 and 4), one
session in lock-step from the take's start frame: `step` at [0, +-0.5] in the character's
frame for 300 frames; with punches, one every 60 frames from frame 20, left and right in
turn, at head height 0.62 m ahead (character frame). It prints the root's straight-line
distance from where it started against the 2.5 m asked, and the frames the controller
refused. Needs `pip install websockets`.
"""

import asyncio
import json
import math
import sys

import websockets

FRAMES = 300
SPEED_M_S = 0.5


async def reply(ws, kind):
    """The next message of type `kind` (poses of a real-time session are skipped)."""
    while True:
        message = json.loads(await ws.recv())
        if message["type"] == "error":
            raise RuntimeError(message["message"])
        if message["type"] == kind:
            return message


async def drive(url, strength, direction, punches):
    async with websockets.connect(url, max_size=None) as ws:
        await reply(ws, "hello")
        await ws.send(json.dumps({"cmd": "mode", "lockstep": True}))
        await reply(ws, "mode")
        await ws.send(json.dumps({"cmd": "settings", "settings": {"punch_strength": strength}}))
        await reply(ws, "settings")
        await ws.send(json.dumps({"cmd": "step", "velocity": [0.0, SPEED_M_S * direction]}))
        start = None
        pose = None
        for frame in range(FRAMES):
            if punches and frame % 60 == 20:
                left = (frame // 60) % 2 == 0
                target = [0.25 if left else -0.15, 1.45, 0.62]
                await ws.send(
                    json.dumps(
                        {
                            "cmd": "punch",
                            "hand": "left" if left else "right",
                            "target": target,
                            "space": "character",
                        }
                    )
                )
            await ws.send(json.dumps({"cmd": "tick", "frames": 1}))
            pose = await reply(ws, "pose")
            if start is None:
                start = pose["root"]["position"]
        end = pose["root"]["position"]
        moved = math.hypot(end[0] - start[0], end[2] - start[2])
        asked = SPEED_M_S * FRAMES / 60.0
        way = "forward" if direction > 0 else "backward"
        print(
            f"punch strength {strength:g}, {way}: {moved:.2f} m of {asked:.1f} "
            f"({100 * moved / asked:.0f} %), {pose['refused']} refused"
        )


async def main():
    args = sys.argv[1:]
    if not args:
        sys.exit(__doc__)
    url = args[0]
    punches = "--no-punches" not in args
    strengths = [float(a) for a in args[1:] if a != "--no-punches"] or [0.5, 4.0]
    for direction in (1, -1):
        for strength in strengths:
            await drive(url, strength, direction, punches)


asyncio.run(main())
