"""``/api/recordings``: list, metadata, download, upload, tag, delete (DESIGN.md §5).

Thin: ids are validated here (``[A-Za-z0-9_-]{1,64}``, so no path leaves the
folder) and the work is done by :mod:`server.recording.store`. The folder is
``app.state.settings.recordings_dir``.
"""

from __future__ import annotations

import asyncio
import multiprocessing
import os
import threading
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Annotated, Any, Literal

from fastapi import APIRouter, Depends, HTTPException, Query, Request, Response
from fastapi import Path as FastApiPath
from fastapi.responses import FileResponse
from pydantic import BaseModel, Field
from starlette.concurrency import run_in_threadpool

from server.api.routes.errors import errors
from server.recording import store, tags
from server.recording.reader import RecordingError

router = APIRouter(prefix="/api/recordings", tags=["recordings"])

#: the largest upload kept, bytes (far above a long flight's recording, README)
MAX_UPLOAD_BYTES = 256 * 2**20


class TagsIn(BaseModel):
    """A recording's tags: ``quality`` good / bad / null (none) and a short note."""

    quality: Literal["good", "bad"] | None = Field(default=None, description="good, bad or null")
    note: str = Field(
        default="", max_length=tags.MAX_NOTE, description=f"at most {tags.MAX_NOTE} characters"
    )


class TagsOut(BaseModel):
    quality: str | None
    note: str


class RecordingOut(BaseModel):
    """A listing entry (DESIGN.md §5); ``channels`` only in ``GET /api/recordings/{id}``."""

    id: str
    task: dict[str, Any] = Field(description="the task spec flown")
    pilot: str
    source: str = Field(description="pilot, learner or controller")
    started_at: str = Field(description="ISO 8601")
    duration_s: float
    size_bytes: int
    return_: float = Field(alias="return", description="undiscounted return (Eq. 2.1)")
    recovered: bool
    learner_id: str | None = None
    tags: TagsOut = Field(description="quality and note (a sidecar file, never the MCAP)")
    channels: dict[str, dict[str, Any]] | None = Field(
        default=None, description="topic → schema, count, rate_hz"
    )


def get_recordings_dir(request: Request) -> Path:
    """The recordings folder of the app's settings (created if missing)."""
    folder = Path(request.app.state.settings.recordings_dir)
    folder.mkdir(parents=True, exist_ok=True)
    return folder


FolderDep = Annotated[Path, Depends(get_recordings_dir)]
#: the id rule in the OpenAPI document (checked by :func:`checked_id`: 400, not 422)
ID_SCHEMA = {"pattern": f"^{store.ID_PATTERN.pattern}$"}
#: a recording (or learner) id in a path
IdPath = Annotated[str, FastApiPath(json_schema_extra=ID_SCHEMA, description="[A-Za-z0-9_-]{1,64}")]
#: a recording id in a body
IdItem = Annotated[str, Field(json_schema_extra=ID_SCHEMA)]


def checked_id(recording_id: str) -> str:
    """``recording_id`` if valid, else HTTP 400 naming the rule."""
    try:
        return store.validate_id(recording_id)
    except store.InvalidRecordingId as exc:
        raise HTTPException(400, str(exc)) from None


def _describe(folder: Path, recording_id: str) -> dict[str, Any]:
    try:
        return store.describe(folder, checked_id(recording_id), full=True)
    except FileNotFoundError:
        raise HTTPException(404, f"no recording with id {recording_id!r}") from None
    except RecordingError as exc:
        raise HTTPException(422, f"recording {recording_id!r} is unreadable: {exc}") from None


@router.get("", response_model=list[RecordingOut], response_model_exclude_unset=True)
def list_recordings(folder: FolderDep) -> list[dict[str, Any]]:
    """Every recording: ``id, task, pilot, source, started_at, duration_s, size_bytes, return``."""
    return store.list_recordings(folder)


@router.get("/{recording_id}", response_model=RecordingOut, responses=errors(400, 404, 422))
def get_recording(recording_id: IdPath, folder: FolderDep) -> dict[str, Any]:
    """The metadata of one recording, with its channels (count, rate)."""
    return _describe(folder, recording_id)


@router.get("/{recording_id}/mcap", responses=errors(400, 404), response_class=FileResponse)
def download_recording(recording_id: IdPath, folder: FolderDep) -> FileResponse:
    """The ``.mcap`` file itself, streamed."""
    path = store.recording_path(folder, checked_id(recording_id))
    if not path.is_file():
        raise HTTPException(404, f"no recording with id {recording_id!r}")
    return FileResponse(path, media_type="application/octet-stream", filename=path.name)


#: bytes handed to the writing thread at once
_WRITE_BYTES = 2**20


@router.post(
    "",
    status_code=201,
    response_model=RecordingOut,
    responses=errors(400, 409, 413, 422, 503),
    openapi_extra={
        "requestBody": {
            "required": True,
            "content": {
                "application/octet-stream": {"schema": {"type": "string", "format": "binary"}}
            },
        }
    },
)
async def upload_recording(
    request: Request,
    folder: FolderDep,
    recording_id: Annotated[str | None, Query(alias="id", json_schema_extra=ID_SCHEMA)] = None,
) -> dict[str, Any]:
    """Upload an ``.mcap`` as the raw request body (``?id=`` names it; default: a new id).

    Kept only if it is a complete studio recording (DESIGN.md §4); garbage, a
    truncated file or a foreign MCAP → 422 and the folder is unchanged. A
    declared ``Content-Length`` beyond the limit → 413 before a byte is read;
    the id of a recording or of the flight being recorded → 409. Writing runs on
    worker threads, validating in a worker process: the API keeps answering.
    """
    declared = request.headers.get("content-length", "")
    if declared.isdigit() and int(declared) > MAX_UPLOAD_BYTES:
        raise HTTPException(
            413, f"upload of {declared} bytes is larger than {MAX_UPLOAD_BYTES} bytes"
        )
    rid = checked_id(recording_id) if recording_id is not None else store.new_id("upload")
    try:
        store.check_free(folder, rid)
    except FileExistsError as exc:
        raise HTTPException(409, str(exc)) from None
    tmp = store.upload_temp_path(folder, rid)
    try:
        size = await _receive(request, tmp)
        if size == 0:
            raise HTTPException(422, "empty upload: send the .mcap file as the request body")
        entry = await validate(tmp, rid)
        await run_in_threadpool(store.commit_upload, folder, rid, tmp, entry)
    except RecordingError as exc:
        # the temporary file's name means nothing to the sender: name the upload instead
        raise HTTPException(422, f"not kept: {str(exc).replace(tmp.name, 'the upload')}") from None
    except FileExistsError as exc:
        raise HTTPException(409, str(exc)) from None
    finally:
        tmp.unlink(missing_ok=True)
    return await run_in_threadpool(_describe, folder, rid)


_validator: ProcessPoolExecutor | None = None
_validator_lock = threading.Lock()


async def validate(tmp: Path, recording_id: str) -> dict[str, Any]:
    """:func:`store.validated_entry` in the upload validator, a worker process of its own:
    reading a recording is Python-bound, and on a thread of this process it would take
    the GIL from the event loop and the physics. 503 if the worker died."""
    global _validator
    with _validator_lock:
        if _validator is None:
            _validator = ProcessPoolExecutor(
                max_workers=1,
                mp_context=multiprocessing.get_context("spawn"),
                initializer=store.exit_with_parent,
                initargs=(os.getpid(),),
            )
        pool = _validator
    try:
        return await asyncio.wrap_future(pool.submit(store.validated_entry, tmp, recording_id))
    except BrokenProcessPool:
        with _validator_lock:
            if _validator is pool:
                _validator = None
        raise HTTPException(503, "the upload validator stopped; send the file again") from None


async def _receive(request: Request, tmp: Path) -> int:
    """Stream the request body into the new file ``tmp`` (written on a worker thread,
    :data:`_WRITE_BYTES` at a time); its size, bytes; 413 beyond :data:`MAX_UPLOAD_BYTES`."""
    size = 0
    pending = bytearray()
    f = await run_in_threadpool(open, tmp, "xb")
    try:
        async for chunk in request.stream():
            size += len(chunk)
            if size > MAX_UPLOAD_BYTES:
                raise HTTPException(413, f"upload larger than {MAX_UPLOAD_BYTES} bytes")
            pending += chunk
            if len(pending) >= _WRITE_BYTES:
                await run_in_threadpool(f.write, bytes(pending))
                pending.clear()
        await run_in_threadpool(f.write, bytes(pending))
    finally:
        await run_in_threadpool(f.close)
    return size


@router.put("/{recording_id}/tags", response_model=RecordingOut, responses=errors(400, 404, 422))
def tag_recording(recording_id: IdPath, body: TagsIn, folder: FolderDep) -> dict[str, Any]:
    """Tag one recording (good / bad / a note) → its listing entry; the tags are kept in
    ``<id>.tags.json`` beside it. A bad quality or an overlong note → 422, unchanged."""
    try:
        tags.write_tags(folder, checked_id(recording_id), body.quality, body.note)
    except FileNotFoundError:
        raise HTTPException(404, f"no recording with id {recording_id!r}") from None
    except ValueError as exc:
        raise HTTPException(422, str(exc)) from None
    return store.describe(folder, recording_id)


@router.delete("/{recording_id}", status_code=204, responses=errors(400, 404))
def delete_recording(recording_id: IdPath, folder: FolderDep) -> Response:
    """Remove one recording."""
    try:
        store.delete_recording(folder, checked_id(recording_id))
    except FileNotFoundError:
        raise HTTPException(404, f"no recording with id {recording_id!r}") from None
    return Response(status_code=204)
