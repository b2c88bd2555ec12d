"""The JSON Schemas of the recording channels (DESIGN.md §4).

One schema per topic. ``foxglove.PoseInFrame`` and ``foxglove.SceneUpdate``
follow the field layout of Foxglove's published message schemas
(https://docs.foxglove.dev/docs/visualization/message-schemas), so that
Foxglove's 3D panel shows the flight; ``SCENE_UPDATE`` covers the parts the
studio writes (deletions, and entities made of cubes and spheres).
``airship_studio.AirshipState`` and ``airship_studio.PilotInput`` are the
studio's own: SI units, NED frame (DESIGN.md §2).
"""

from __future__ import annotations

import json
from typing import Any

from mcap.well_known import MessageEncoding, SchemaEncoding

#: the /airship/state fields, in AirshipState field order (ARCHITECTURE.md, sim seam)
STATE_FIELDS: tuple[str, ...] = (
    "t", "x", "y", "z", "phi", "theta", "psi", "u", "v", "w",
    "p", "q", "r", "thrust_main", "tilt", "thrust_tail",
)  # fmt: skip

#: the units of STATE_FIELDS, for the schema descriptions and `info`
STATE_UNITS: dict[str, str] = {
    "t": "s since session start", "x": "m, NED north", "y": "m, NED east",
    "z": "m, NED down", "phi": "rad, roll", "theta": "rad, pitch", "psi": "rad, yaw",
    "u": "m/s, body x", "v": "m/s, body y", "w": "m/s, body z",
    "p": "rad/s, body roll rate", "q": "rad/s, body pitch rate", "r": "rad/s, body yaw rate",
    "thrust_main": "N, actual main thrust T_M", "tilt": "rad, actual thrust tilt mu",
    "thrust_tail": "N, actual tail thrust T_T",
    "dx": "m, task error forward (heading frame)", "dy": "m, task error right (heading frame)",
    "dz": "m, task error down", "dpsi": "rad, heading error wrapped to (-pi, pi]",
    "du": "m/s, box minus airship speed, forward", "dv": "m/s, box minus airship speed, right",
    "dw": "m/s, box minus airship speed, down", "dr": "rad/s, box minus airship yaw rate",
}  # fmt: skip

#: the task error ``sim.TaskError`` (heading frame, DESIGN.md §2), in its field order, also
#: carried by /airship/state so the return is recomputed exactly (reader.recorded_return)
ERROR_FIELDS: tuple[str, ...] = ("dx", "dy", "dz", "dpsi", "du", "dv", "dw", "dr")

#: the optional /airship/state field of a mission's progress term, 1/s (``sim.TaskRun.legs_to_go``;
#: written while it is not 0, read as 0 where it is absent)
LEGS_TO_GO = "legs_to_go"

#: the /pilot/input command fields (numbers), in the order of Recording.cmd
COMMAND_FIELDS: tuple[str, ...] = ("thrust_main_cmd", "tilt_cmd", "thrust_tail_cmd")

#: the input sources of DESIGN.md §4
SOURCES: tuple[str, ...] = ("serial", "sliders", "api", "synthetic", "learner")

#: the name of the session metadata record
SESSION_METADATA = "airship_studio.session"
#: the name of the metadata record written at the end: ``duration_s``, ``return``,
#: ``state_samples`` (so a listing needs no full read; the reader checks it)
SUMMARY_METADATA = "airship_studio.summary"

MESSAGE_ENCODING = MessageEncoding.JSON
SCHEMA_ENCODING = SchemaEncoding.JSONSchema


def _number(description: str) -> dict[str, Any]:
    return {"type": "number", "description": description}


def _object(title: str, description: str, properties: dict[str, Any]) -> dict[str, Any]:
    return {"title": title, "description": description, "type": "object", "properties": properties}


def _time(description: str) -> dict[str, Any]:
    return {
        "type": "object",
        "title": "time",
        "properties": {
            "sec": {"type": "integer", "minimum": 0},
            "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999},
        },
        "description": description,
    }


def _vector3(description: str) -> dict[str, Any]:
    return _object(
        "foxglove.Vector3",
        description,
        {axis: _number(f"{axis} coordinate length") for axis in ("x", "y", "z")},
    )


def _pose(description: str) -> dict[str, Any]:
    quaternion = _object(
        "foxglove.Quaternion",
        "Quaternion denoting orientation in 3D space",
        {k: _number(f"{k} value") for k in ("x", "y", "z", "w")},
    )
    return _object(
        "foxglove.Pose",
        description,
        {"position": _vector3("Point denoting position in 3D space"), "orientation": quaternion},
    )


def _color(description: str) -> dict[str, Any]:
    return _object(
        "foxglove.Color",
        description,
        {
            k: _number(f"{name} value between 0 and 1")
            for k, name in zip("rgba", ("Red", "Green", "Blue", "Alpha"), strict=True)
        },
    )


def _primitive(title: str, description: str, pose: str, size: str) -> dict[str, Any]:
    return {
        "type": "array",
        "items": _object(
            title,
            description,
            {"pose": _pose(pose), "size": _vector3(size), "color": _color("Color")},
        ),
    }


POSE_IN_FRAME: dict[str, Any] = {
    "title": "foxglove.PoseInFrame",
    "description": "A timestamped pose for an object or reference frame in 3D space",
    "type": "object",
    "properties": {
        "timestamp": _time("Timestamp of pose"),
        "frame_id": {
            "type": "string",
            "description": "Frame of reference for pose position and orientation",
        },
        "pose": _pose("Pose in 3D space"),
    },
}

SCENE_UPDATE: dict[str, Any] = {
    "title": "foxglove.SceneUpdate",
    "description": "An update to the entities displayed in a 3D scene",
    "type": "object",
    "properties": {
        "deletions": {
            "type": "array",
            "items": _object(
                "foxglove.SceneEntityDeletion",
                "Command to remove previously published entities",
                {
                    "timestamp": _time("Only matching entities earlier than this are deleted"),
                    "type": {
                        "type": "integer",
                        "enum": [0, 1],
                        "description": "0 MATCHING_ID, 1 ALL",
                    },
                    "id": {"type": "string"},
                },
            ),
        },
        "entities": {
            "type": "array",
            "items": _object(
                "foxglove.SceneEntity",
                "A visual element in a 3D scene",
                {
                    "timestamp": _time("Timestamp of the entity"),
                    "frame_id": {"type": "string", "description": "Frame of reference"},
                    "id": {"type": "string", "description": "Identifier for the entity"},
                    "lifetime": {
                        "type": "object",
                        "title": "duration",
                        "properties": {
                            "sec": {"type": "integer"},
                            "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999},
                        },
                    },
                    "frame_locked": {"type": "boolean"},
                    "cubes": _primitive(
                        "foxglove.CubePrimitive",
                        "A cube or rectangular prism",
                        "Position of the center of the cube and its orientation",
                        "Size of the cube along each axis",
                    ),
                    "spheres": _primitive(
                        "foxglove.SpherePrimitive",
                        "A sphere or ellipsoid",
                        "Position of the center of the sphere and its orientation",
                        "Size (diameter) of the sphere along each axis",
                    ),
                },
            ),
        },
    },
}

AIRSHIP_STATE: dict[str, Any] = {
    "title": "airship_studio.AirshipState",
    "description": "Airship state at sim time t (Eqs. 5.7-5.17); actuators are the actual "
    "values; dx, dy, dz, dpsi the task error at t",
    "type": "object",
    "properties": {**{name: _number(STATE_UNITS[name]) for name in STATE_FIELDS + ERROR_FIELDS},
                   LEGS_TO_GO: _number("1/s, a mission's progress term of the reward: the "
                                       "costs of the legs after the current one")},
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
}


def schema_bytes(schema: dict[str, Any]) -> bytes:
    """The schema as stored in the MCAP Schema record (compact UTF-8 JSON)."""
    return json.dumps(schema, separators=(",", ":")).encode()
