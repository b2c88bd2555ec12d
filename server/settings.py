"""The studio's one settings object (host, ports, token, folders, serial link)."""

from __future__ import annotations

import ipaddress
import os
import secrets
from dataclasses import dataclass, replace
from pathlib import Path

#: environment variable holding the bearer token (DESIGN.md §5)
TOKEN_ENV = "AIRSHIP_STUDIO_TOKEN"


def is_loopback(host: str) -> bool:
    """Whether ``host`` only accepts connections from this machine."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


@dataclass(frozen=True)
class Settings:
    """How the studio runs.

    Attributes:
        host: address of the HTTP server (127.0.0.1 by default, DESIGN.md §5).
        port: HTTP port (dashboard, API, the proxied 3D view).
        viser_port: port of the viser server; viser always binds 127.0.0.1 and
            is reached from other machines only through the token-checked
            proxy at ``/viser/``.
        token: bearer token; required on every endpoint but ``/api/health``
            when ``host`` is not a loopback address.
        recordings_dir: where flights are recorded (DESIGN.md §4).
        serial_port: the Arduino's serial device (``None``: none configured).
        baud: serial baud rate (115200, DESIGN.md §3).
        calibration_path: the saved RC calibration (JSON).
    """

    host: str = "127.0.0.1"
    port: int = 8000
    viser_port: int = 8080
    token: str | None = None
    recordings_dir: Path = Path("recordings")
    serial_port: str | None = None
    baud: int = 115200
    calibration_path: Path = Path.home() / ".config" / "airship-studio" / "calibration.json"

    def __post_init__(self) -> None:
        for name in ("port", "viser_port"):
            value = getattr(self, name)
            if not 0 <= value <= 65535:
                raise ValueError(f"{name} must be a TCP port 0-65535, got {value}")
        if self.port == self.viser_port and self.port != 0:
            raise ValueError(f"port and viser_port must differ, both are {self.port}")
        if self.baud <= 0:
            raise ValueError(f"baud must be positive, got {self.baud}")
        if self.token is not None and len(self.token) < 8:
            raise ValueError("token must be at least 8 characters")

    @property
    def jobs_dir(self) -> Path:
        """Where the job runner keeps its job records (inside the recordings folder)."""
        return self.recordings_dir / ".jobs"

    @property
    def learners_dir(self) -> Path:
        """Where trained learners are saved: ``learners/`` in the recordings folder."""
        return self.recordings_dir / "learners"

    @property
    def auth_required(self) -> bool:
        """Bearer token needed: the HTTP server listens beyond this machine."""
        return not is_loopback(self.host)

    def with_token(self) -> Settings:
        """These settings with a token: given, from ``AIRSHIP_STUDIO_TOKEN``, or generated."""
        if self.token is not None:
            return self
        return replace(self, token=os.environ.get(TOKEN_ENV) or secrets.token_urlsafe(24))
