"""The live-mode wire format: Observations, Actions and the run's info as versioned JSON.

JSON because a client in any language (C with zenoh-pico, Rust, Python) reads
it; Python's float repr round-trips exactly, so a remote agent sees the very
numbers an in-process agent sees. Byte strings are hex. ``docs/protocol.md``
documents every field. Decoding never trusts its input: anything malformed,
oversize or of the wrong version raises ``WireError``, which the receiver
counts and drops.
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np

from agents.api import Action, Observation, PlatformSpec, RxFrame, TxFrame

VERSION = 2
"""2: agents' liveliness tokens carry an instance id, and the emulator accepts one agent per robot."""
MAX_MESSAGE_BYTES = 65536


class WireError(ValueError):
    pass


def _dumps(obj: dict[str, Any]) -> bytes:
    return json.dumps(obj, separators=(",", ":"), allow_nan=False).encode()


def _loads(data: bytes, kind: str, limit: int = MAX_MESSAGE_BYTES) -> dict[str, Any]:
    if len(data) > limit:
        raise WireError(f"{kind}: {len(data)} bytes, over the {limit}-byte limit")
    try:
        obj = json.loads(data)
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise WireError(f"{kind}: not JSON ({e})") from None
    except RecursionError:  # [[[[... deeper than the parser's stack: 10 KB of brackets is enough
        raise WireError(f"{kind}: nested too deeply") from None
    if not isinstance(obj, dict) or obj.get("v") != VERSION:
        raise WireError(f"{kind}: not a version {VERSION} message")
    return obj


def _int(obj: dict, key: str) -> int:
    value = obj.get(key)
    if not isinstance(value, int) or isinstance(value, bool):
        raise WireError(f"{key}: expected an integer")
    return value


def _floats(obj: dict, key: str) -> tuple[float, ...]:
    value = obj.get(key)
    if not isinstance(value, list) or not all(isinstance(v, int | float) and not isinstance(v, bool)
                                              for v in value):
        raise WireError(f"{key}: expected a list of numbers")
    return tuple(float(v) for v in value)


def _number(obj: dict, key: str, default: float | None = None) -> float | None:
    """A finite number under ``key`` (``default`` when absent)."""
    if key not in obj:
        return default
    value = obj[key]
    if not isinstance(value, int | float) or isinstance(value, bool) or not abs(value) < 1e6:
        raise WireError(f"{key}: expected a finite number")
    return float(value)


def _hex(value: Any, key: str) -> bytes:
    if not isinstance(value, str):
        raise WireError(f"{key}: expected a hex string")
    try:
        return bytes.fromhex(value)
    except ValueError:
        raise WireError(f"{key}: not hex") from None


MAX_IMAGE_BYTES = 4096 * 4096 * 3
"""The largest camera image an Observation's attachment may carry."""


def encode_observation(robot: int, obs: Observation) -> bytes:
    """The JSON part of an Observation; a camera image travels beside it (``image_attachment``)."""
    obj: dict[str, Any] = {
        "v": VERSION, "robot": robot, "tick": obs.tick, "t_s": obs.t_s,
        "proximity": list(obs.proximity), "floor": list(obs.floor), "wheel_steps": list(obs.wheel_steps),
        "rx": [{"payload": f.payload.hex(), "source": f.source, "rssi_dbm": f.rssi_dbm, "t_s": f.t_s} for f in obs.rx],
        "neighbours": [[n, r, b] for n, r, b in obs.neighbours]}
    if obs.laser:
        obj["laser"] = [float(r) for r in obs.laser]
    if obs.fiducials is None or obs.fiducials:
        obj["fiducials"] = None if obs.fiducials is None else [[int(i), float(d), float(b), float(o)]
                                                               for i, d, b, o in obs.fiducials]
    if obs.camera_pan_rad is not None:
        obj["camera_pan_rad"] = float(obs.camera_pan_rad)
    if obs.camera is not None:
        height, width, channels = np.shape(obs.camera)
        obj["camera"] = {"height_px": height, "width_px": width, "channels": channels, "encoding": "bgr8"}
    return _dumps(obj)


def image_attachment(obs: Observation) -> bytes | None:
    """The camera image as raw bytes (rows top to bottom, pixels left to right, B G R, one byte each):
    lossless, so a remote controller sees the very pixels an in-process one sees."""
    return None if obs.camera is None else np.ascontiguousarray(obs.camera, dtype=np.uint8).tobytes()


def _image(obj: dict, attachment: bytes | None) -> np.ndarray | None:
    camera = obj.get("camera")
    if camera is None:
        return None
    if not isinstance(camera, dict) or camera.get("encoding") != "bgr8" or camera.get("channels") != 3:
        raise WireError("camera: expected {height_px, width_px, channels: 3, encoding: bgr8}")
    height, width = _int(camera, "height_px"), _int(camera, "width_px")
    size = height * width * 3
    if not 0 < size <= MAX_IMAGE_BYTES or attachment is None or len(attachment) != size:
        raise WireError(f"camera: the attachment must hold height_px x width_px x 3 = {size} bytes")
    return np.frombuffer(attachment, np.uint8).reshape(height, width, 3).copy()


def decode_observation(data: bytes, attachment: bytes | None = None) -> tuple[int, Observation]:
    obj = _loads(data, "observation")
    steps = obj.get("wheel_steps")
    if not isinstance(steps, list) or len(steps) != 2 or not all(isinstance(s, int) for s in steps):
        raise WireError("wheel_steps: expected two integers")
    rx = obj.get("rx", [])
    if not isinstance(rx, list):
        raise WireError("rx: expected a list")
    frames = []
    for f in rx:
        if not isinstance(f, dict):
            raise WireError("rx: expected objects")
        frames.append(RxFrame(_hex(f.get("payload"), "rx.payload"), _int(f, "source"),
                              float(_floats({"x": [f.get("rssi_dbm")]}, "x")[0]),
                              float(_floats({"x": [f.get("t_s")]}, "x")[0])))
    t = _floats({"t_s": [obj.get("t_s")]}, "t_s")[0]
    neighbours = obj.get("neighbours", [])
    if not isinstance(neighbours, list) or not all(
            isinstance(n, list) and len(n) == 3 and isinstance(n[0], int) for n in neighbours):
        raise WireError("neighbours: expected [id, range_m, bearing_rad] triples")
    seen = tuple((n[0], *_floats({"neighbours": n[1:]}, "neighbours")) for n in neighbours)
    laser = _floats(obj, "laser") if "laser" in obj else ()
    fiducials: tuple | None = ()
    if "fiducials" in obj:
        marks = obj["fiducials"]
        if marks is None:
            fiducials = None
        elif isinstance(marks, list) and all(isinstance(m, list) and len(m) == 4 and isinstance(m[0], int)
                                             and not isinstance(m[0], bool) for m in marks):
            fiducials = tuple((m[0], *_floats({"fiducials": m[1:]}, "fiducials")) for m in marks)
        else:
            raise WireError("fiducials: expected null or [id, distance_m, bearing_rad, orientation_rad] lists")
    pan = _number(obj, "camera_pan_rad")
    return _int(obj, "robot"), Observation(t_s=t, tick=_int(obj, "tick"), proximity=_floats(obj, "proximity"),
                                           floor=_floats(obj, "floor"), wheel_steps=(steps[0], steps[1]),
                                           rx=tuple(frames), neighbours=seen, laser=laser, fiducials=fiducials,
                                           camera=_image(obj, attachment), camera_pan_rad=pan)


def encode_action(robot: int, tick: int, action: Action) -> bytes:
    obj = {"v": VERSION, "robot": robot, "tick": tick, "wheels": [float(w) for w in action.wheels],
           "tx": [{"payload": f.payload.hex(), "destination": f.destination} for f in action.tx],
           "leds": None if action.leds is None else list(action.leds)}
    if action.camera_pan_rad_s:
        obj["camera_pan_rad_s"] = float(action.camera_pan_rad_s)
    return _dumps(obj)


def decode_action(data: bytes) -> tuple[int, int, Action]:
    obj = _loads(data, "action")
    wheels = _floats(obj, "wheels")
    if len(wheels) != 2 or not all(abs(w) < 1e6 for w in wheels):
        raise WireError("wheels: expected two finite numbers")
    tx = obj.get("tx", [])
    if not isinstance(tx, list) or len(tx) > 16:
        raise WireError("tx: expected a list of at most 16 frames")
    frames = []
    for f in tx:
        if not isinstance(f, dict):
            raise WireError("tx: expected objects")
        destination = _int(f, "destination")
        if not 0 <= destination <= 0xFFFF:
            raise WireError("tx.destination: expected 0..65535")
        frames.append(TxFrame(_hex(f.get("payload"), "tx.payload"), destination))
    leds = obj.get("leds")
    if leds is not None and (not isinstance(leds, list) or not all(isinstance(v, int) for v in leds)):
        raise WireError("leds: expected null or a list of integers")
    pan = _number(obj, "camera_pan_rad_s", 0.0)
    return _int(obj, "robot"), _int(obj, "tick"), Action(wheels=(wheels[0], wheels[1]), tx=tuple(frames),
                                                         leds=None if leds is None else tuple(leds),
                                                         camera_pan_rad_s=pan)


MAX_REPORT_BYTES = 64 << 20
"""An agent's end-of-run report may be long (a value per tick): its own limit."""


def encode_report(robot: int, report: dict[str, Any]) -> bytes:
    """What an agent's ``report()`` says after the run (the scenario reads its metrics from it)."""
    return _dumps({"v": VERSION, "robot": robot, "report": report})


def decode_report(data: bytes) -> dict[str, Any]:
    if len(data) > MAX_REPORT_BYTES:
        raise WireError(f"report: {len(data)} bytes, over the {MAX_REPORT_BYTES}-byte limit")
    try:
        obj = json.loads(data)
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as e:
        raise WireError(f"report: not JSON ({type(e).__name__})") from None
    if not isinstance(obj, dict) or obj.get("v") != VERSION or not isinstance(obj.get("report"), dict):
        raise WireError(f"report: not a version {VERSION} report")
    return obj["report"]


def decode_message(data: bytes, kind: str) -> dict[str, Any]:
    """An event, a join or a clock message: a version 2 JSON object within the ordinary size limit (only the
    info and reports have larger ones)."""
    return _loads(data, kind)


def encode_join(robot: int, instance: str, controller: str, version: str) -> bytes:
    """What an agent says on ``tb/S/join`` before declaring its token: who drives the robot."""
    return _dumps({"v": VERSION, "robot": robot, "instance": instance, "controller": controller, "version": version})


def encode_info(info: dict[str, Any]) -> bytes:
    return _dumps({"v": VERSION, **info})


MAX_INFO_BYTES = 16 << 20
"""The info is sent once and may carry a controller's data (seed 000's trained networks): its own limit."""


def decode_info(data: bytes) -> dict[str, Any]:
    return _loads(data, "info", MAX_INFO_BYTES)


def decode_world(data: bytes) -> dict[str, Any]:
    """A world state or a scene for viewers (``tb/S/world``, ``tb/S/scene``): an entry per robot, so the
    info's limit, not the ordinary one."""
    return _loads(data, "world", MAX_INFO_BYTES)


def platform_to_dict(spec: PlatformSpec) -> dict[str, Any]:
    return {k: list(v) if isinstance(v, tuple) else v for k, v in spec.__dict__.items()}


def platform_from_dict(obj: dict[str, Any]) -> PlatformSpec:
    values = {k: tuple(v) if isinstance(v, list) else v for k, v in obj.items()}
    return PlatformSpec(**values)


def rng_from_dict(obj: dict[str, Any]) -> np.random.Generator:
    """The agent's generator, rebuilt from the seed sequence the emulator would have used."""
    return np.random.default_rng(np.random.SeedSequence(int(obj["entropy"]), spawn_key=tuple(obj["spawn_key"])))
