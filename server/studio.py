"""The composition root: builds the live flight, the job runner, the FastAPI app and
viser, and runs them (``airship-studio serve``, :mod:`server.cli.serve`).

A pilot opens the printed URL and flies the simulated MAE Blimp into the
virtual target box (Ch. 5.3, 6.1) with the RC transmitter (serial link),
a gamepad (browser Gamepad API → ``api`` input) or the on-screen sliders.

Threads: uvicorn (main thread, HTTP), viser (its own event loop), the
physics loop (:class:`server.live.flight.FlightLoop`, 100 Hz), the display
(:class:`server.live.scene.SceneUpdater`, 30 Hz) and the serial reader. Ctrl-C /
SIGTERM stops uvicorn (open streams get 1 s), then the loops and viser.

Security (DESIGN.md §5): both servers bind 127.0.0.1 by default. With
``--host`` set to anything else, every endpoint but ``/api/health`` needs
``Authorization: Bearer <token>`` and viser still binds 127.0.0.1 only: the
3D view reaches remote browsers solely through the token-checked proxy at
``/viser/`` of the HTTP server.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from functools import partial
from typing import Any

from server.learning.training import load_learner
from server.live.clock import Clock
from server.live.service import LiveFlight
from server.settings import Settings, prepare_recordings_dir
from sim import AirshipParams

#: how long a stop waits for viser's server thread, s
VISER_STOP_S = 0.5


def live_flight(
    settings: Settings,
    viser_server: Any = None,
    clock: Clock | None = None,
    params: AirshipParams | None = None,
    record: bool = True,
) -> LiveFlight:
    """The studio's live flight, its autonomy flying the learners of
    ``settings.learners_dir`` (arguments: :class:`server.live.service.LiveFlight`)."""
    return LiveFlight(
        settings,
        viser_server=viser_server,
        clock=clock,
        params=params,
        record=record,
        load_learner=partial(load_learner, settings.learners_dir),
    )


def serve(settings: Settings, log_level: str = "info", with_demos: bool = False) -> int:
    """Run the studio until Ctrl-C / SIGTERM: recover crash leftovers in the recordings
    folder (with the bundled demonstrations copied in when ``with_demos``), then viser,
    the live flight, the job runner and uvicorn; never returns (``os._exit``)."""
    import uvicorn
    import viser

    from server.api.app import create_app
    from server.api.viser_guard import guard_viser
    from server.learning.jobs import JobRunner
    from server.logs import configure as configure_log

    configure_log(log_level)
    copied = prepare_recordings_dir(settings.recordings_dir, with_demos=with_demos)
    print(
        f"Airship Studio: recordings in {settings.recordings_dir}"
        + (f" ({len(copied)} bundled demonstrations copied in)" if copied else ""),
        flush=True,
    )
    from server.recording.recovery import recover_folder

    for recovered in recover_folder(settings.recordings_dir):  # crash leftovers (DESIGN.md §4)
        print(f"Airship Studio: recovered {recovered.recording_id}: {recovered.note}", flush=True)
    viser_server = viser.ViserServer(host="127.0.0.1", port=settings.viser_port, verbose=False)
    guard_viser(viser_server, settings)
    flight = live_flight(settings, viser_server=viser_server)
    flight.open(wait=False)  # the studio answers while its flight code warms up
    jobs = JobRunner(settings.jobs_dir)  # training, missions and practice (/api/jobs)
    jobs.start()
    app = create_app(settings, flight, jobs=jobs)
    uvicorn_level = "debug" if log_level == "debug" else "warning"
    config = uvicorn.Config(
        app,
        host=settings.host,
        port=settings.port,
        log_level=uvicorn_level,
        timeout_graceful_shutdown=1,
        access_log=False,
    )
    server = uvicorn.Server(config)
    # open event streams end as soon as a stop begins, not at the graceful timeout
    app.state.stopping = lambda: server.should_exit
    url = f"http://{settings.host}:{settings.port}/"
    if settings.auth_required:
        url += f"?token={settings.token}"
        print(f"Airship Studio: bearer token {settings.token}", flush=True)
    print(f"Airship Studio: open {url}", flush=True)
    # uvicorn catches SIGINT/SIGTERM, shuts down, then re-raises the signal into the
    # handler that was installed before it: this one, so the cleanup below still runs
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda signum, frame: None)
    try:
        server.run()
    finally:
        jobs.shutdown(timeout_s=1.0)
        flight.close()  # stops the flight and finalises its recording
        # viser's stop() waits up to 6 s for its thread, which waits for any client that
        # opened a TCP connection but never finished the websocket handshake; nothing
        # depends on it any more (os._exit below closes its sockets), so it gets a bound
        stopper = threading.Thread(target=viser_server.stop, name="viser-stop", daemon=True)
        stopper.start()
        stopper.join(VISER_STOP_S)
    print("Airship Studio: stopped", flush=True)
    sys.stderr.flush()
    # Every thread is stopped and every file closed; skip the interpreter's teardown,
    # whose C-level part (numba/LLVM, viser) takes seconds on a loaded machine and would
    # break "Ctrl-C stops within 3 s".
    os._exit(0)
