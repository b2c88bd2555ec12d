"""The JSON Schemas of the recording channels (DESIGN.md §4).

One schema per topic. The ``foxglove.*`` schemas (``PoseInFrame``,
``SceneUpdate``, ``FrameTransforms``) are Foxglove's own, vendored unedited
from the npm package ``@foxglove/schemas`` (``foxglove/SOURCE.md`` beside this
file), so Foxglove's 3D panel reads the flight as it reads its own messages.
``airship_studio.AirshipState`` and ``airship_studio.PilotInput`` are the
studio's own: SI units, NED frame (DESIGN.md §2).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from mcap.well_known import MessageEncoding, SchemaEncoding

from sim import flight_data

#: the /airship/state fields: AirshipState's, then sim.TaskError's (heading frame, DESIGN.md
#: §2), so the return is recomputed exactly (reader.recorded_return); their units describe them
STATE_FIELDS: tuple[str, ...] = flight_data.STATE_FIELDS
ERROR_FIELDS: tuple[str, ...] = flight_data.ERROR_FIELDS
STATE_UNITS: dict[str, str] = flight_data.UNITS

#: the optional /airship/state field of a mission's progress term, 1/s (``sim.TaskRun.legs_to_go``;
#: written while it is not 0, read as 0 where it is absent)
LEGS_TO_GO = "legs_to_go"

#: the /pilot/input command fields (numbers), in the order of Recording.cmd
COMMAND_FIELDS: tuple[str, ...] = ("thrust_main_cmd", "tilt_cmd", "thrust_tail_cmd")

#: the input sources of DESIGN.md §4
SOURCES: tuple[str, ...] = ("serial", "sliders", "api", "synthetic", "learner", "controller")

#: the name of the session metadata record
SESSION_METADATA = "airship_studio.session"
#: the name of the metadata record written at the end: ``duration_s``, ``return``,
#: ``state_samples`` (so a listing needs no full read; the reader checks it)
SUMMARY_METADATA = "airship_studio.summary"

MESSAGE_ENCODING = MessageEncoding.JSON
SCHEMA_ENCODING = SchemaEncoding.JSONSchema


def _number(description: str) -> dict[str, Any]:
    return {"type": "number", "description": description}


#: the vendored official Foxglove schemas (foxglove/SOURCE.md)
FOXGLOVE_DIR = Path(__file__).resolve().parent / "foxglove"


def foxglove_schema(name: str) -> dict[str, Any]:
    """The official JSON Schema ``foxglove.<name>`` (e.g. ``SceneUpdate``), as vendored."""
    schema: dict[str, Any] = json.loads((FOXGLOVE_DIR / f"{name}.json").read_text("utf-8"))
    return schema


POSE_IN_FRAME = foxglove_schema("PoseInFrame")
SCENE_UPDATE = foxglove_schema("SceneUpdate")
FRAME_TRANSFORMS = foxglove_schema("FrameTransforms")

AIRSHIP_STATE: dict[str, Any] = {
    "title": "airship_studio.AirshipState",
    "description": "Airship state at sim time t (Eqs. 5.7-5.17); actuators are the actual "
    "values; dx, dy, dz, dpsi the task error at t",
    "type": "object",
    "properties": {
        **{name: _number(STATE_UNITS[name]) for name in STATE_FIELDS + ERROR_FIELDS},
        LEGS_TO_GO: _number(
            "1/s, a mission's progress term of the reward: the "
            "costs of the legs after the current one"
        ),
    },
    "required": list(STATE_FIELDS + ERROR_FIELDS),
}

PILOT_INPUT: dict[str, Any] = {
    "title": "airship_studio.PilotInput",
    "description": "Pilot stick input as received and the commands it maps to (DESIGN.md §3)",
    "type": "object",
    "properties": {
        "t": _number("s since session start"),
        "source": {"type": "string", "enum": list(SOURCES)},
        "pwm": {
            "type": "array",
            "items": {"type": "integer"},
            "description": "pulse widths in µs as received, channel 1 first; empty when none",
        },
        "thrust_main_cmd": _number("N, commanded main thrust"),
        "tilt_cmd": _number("rad, commanded thrust tilt"),
        "thrust_tail_cmd": _number("N, commanded tail thrust"),
        "link_ok": {"type": "boolean"},
    },
    "required": ["t", "source", "pwm", *COMMAND_FIELDS, "link_ok"],
}

#: topic → (schema name, schema)
TOPICS: dict[str, tuple[str, dict[str, Any]]] = {
    "/airship/pose": ("foxglove.PoseInFrame", POSE_IN_FRAME),
    "/target/pose": ("foxglove.PoseInFrame", POSE_IN_FRAME),
    "/airship/state": ("airship_studio.AirshipState", AIRSHIP_STATE),
    "/pilot/input": ("airship_studio.PilotInput", PILOT_INPUT),
    "/scene": ("foxglove.SceneUpdate", SCENE_UPDATE),
    "/tf": ("foxglove.FrameTransforms", FRAME_TRANSFORMS),
}


def schema_bytes(schema: dict[str, Any]) -> bytes:
    """The schema as stored in the MCAP Schema record (compact UTF-8 JSON)."""
    return json.dumps(schema, separators=(",", ":")).encode()
