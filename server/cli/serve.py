"""``airship-studio serve``: its arguments, then :func:`server.studio.serve`."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from server.logs import LEVELS
from server.settings import TOKEN_ENV, Settings, default_recordings_dir


def configure(parser: argparse.ArgumentParser) -> None:
    d = Settings()
    parser.add_argument(
        "--host",
        default=d.host,
        help="address to listen on (default 127.0.0.1; any other needs the token)",
    )
    parser.add_argument("--port", type=int, default=d.port, help="HTTP port (dashboard, API)")
    parser.add_argument(
        "--viser-port",
        type=int,
        default=d.viser_port,
        help="viser port (always bound to 127.0.0.1)",
    )
    parser.add_argument(
        "--serial",
        metavar="PORT",
        default=None,
        help="the Arduino's serial port, e.g. /dev/ttyUSB0",
    )
    parser.add_argument("--baud", type=int, default=d.baud, help="serial baud (115200)")
    parser.add_argument(
        "--recordings",
        metavar="DIR",
        type=Path,
        default=None,
        help="folder of the MCAP recordings (default ./recordings if it "
        "exists, else the user data folder, created with the bundled "
        "demonstrations; DESIGN.md §4)",
    )
    parser.add_argument(
        "--calibration",
        metavar="FILE",
        type=Path,
        default=d.calibration_path,
        help="RC calibration file (JSON; written by the dashboard)",
    )
    parser.add_argument(
        "--token",
        default=None,
        help=f"bearer token off localhost (default ${TOKEN_ENV} or generated)",
    )
    parser.add_argument(
        "--allowed-host",
        metavar="NAME",
        action="append",
        default=[],
        help="a Host name to serve besides 127.0.0.1/localhost and --host "
        "(repeatable; '*': any), e.g. the machine's name on the LAN",
    )
    parser.add_argument(
        "--log-level",
        choices=LEVELS,
        default="info",
        help="server log on stderr: info = jobs, writes and errors; debug = every request too",
    )


def run(args: argparse.Namespace) -> int:
    from server.studio import serve

    try:
        settings = Settings(
            host=args.host,
            port=args.port,
            viser_port=args.viser_port,
            token=args.token,
            recordings_dir=args.recordings or default_recordings_dir(),
            serial_port=args.serial,
            baud=args.baud,
            calibration_path=args.calibration,
            allowed_hosts=tuple(args.allowed_host),
        )
    except ValueError as exc:
        print(f"airship-studio serve: {exc}", file=sys.stderr)
        return 2
    if settings.auth_required:
        settings = settings.with_token()
    return serve(settings, args.log_level, with_demos=args.recordings is None)
