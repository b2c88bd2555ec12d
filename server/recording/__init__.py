"""MCAP recordings of flights (DESIGN.md §4): write, read, recover, store.

::

    rec = SessionRecorder.start(folder, recording_id, session_meta)
    rec.add(sample)                  # every physics step, never blocks
    summary = rec.finish()           # {"recording_id", "duration_s", "path", "return", "error"}
    recording = read_recording(path) # arrays: t, state (N, 16), cmd, target, meta, return
    recover_folder(folder)           # at server start: leftover .part → .mcap
"""

from server.recording.reader import Recording, RecordingError, flight_return, read_recording
from server.recording.recovery import Recovered, recover_folder, recover_part
from server.recording.store import (
    InvalidRecordingId,
    delete_recording,
    describe,
    list_recordings,
    recording_path,
    validate_id,
)
from server.recording.writer import SessionRecorder

__all__ = [
    "InvalidRecordingId",
    "Recording",
    "RecordingError",
    "Recovered",
    "SessionRecorder",
    "delete_recording",
    "describe",
    "flight_return",
    "list_recordings",
    "read_recording",
    "recording_path",
    "recover_folder",
    "recover_part",
    "validate_id",
]
