"""The studio's one settings object (host, ports, token, folders, serial link)."""

from __future__ import annotations

import argparse
import ipaddress
import os
import secrets
import shutil
from dataclasses import dataclass, field, replace
from pathlib import Path

#: environment variable holding the bearer token (DESIGN.md §5)
TOKEN_ENV = "AIRSHIP_STUDIO_TOKEN"
#: bind addresses meaning "every interface"
WILDCARD_HOSTS = ("0.0.0.0", "::", "")

_PACKAGE = Path(__file__).resolve().parent
_CHECKOUT = _PACKAGE.parent


def _shipped(installed: str, checkout: str) -> Path:
    """A folder of the distribution: ``server/<installed>`` in an installed wheel, else
    the checkout's top-level ``<checkout>`` (a source tree or an editable install)."""
    inside = _PACKAGE / installed
    return inside if inside.is_dir() else _CHECKOUT / checkout


def static_dir() -> Path:
    """The dashboard (``static/`` of the layout, DESIGN.md §1)."""
    return _shipped("_static", "static")


def bundled_recordings_dir() -> Path:
    """The bundled demonstrations ``demo-*.mcap`` (``recordings/`` of the layout)."""
    return _shipped("_recordings", "recordings")


def user_recordings_dir() -> Path:
    """``$XDG_DATA_HOME/airship-studio/recordings`` (``~/.local/share/...`` by default)."""
    data = os.environ.get("XDG_DATA_HOME") or str(Path.home() / ".local" / "share")
    return Path(data) / "airship-studio" / "recordings"


def default_recordings_dir() -> Path:
    """Where recordings go unless a command is told (DESIGN.md §4): ``./recordings`` when
    the current folder has one (a checkout, or a folder the user made), else the user
    data folder :func:`user_recordings_dir`."""
    here = Path("recordings")
    return here if here.is_dir() else user_recordings_dir()


def add_folder_arguments(
    parser: argparse.ArgumentParser, recordings_help: str, learners: bool = True
) -> None:
    """A command's ``--recordings-dir`` (default :func:`default_recordings_dir`, as the
    studio) and, with ``learners``, ``--learners-dir`` (default ``<recordings-dir>/learners``)."""
    parser.add_argument(
        "--recordings-dir",
        type=Path,
        default=default_recordings_dir(),
        help=f"{recordings_help} (default: as the studio)",
    )
    if learners:
        parser.add_argument(
            "--learners-dir",
            type=Path,
            default=None,
            help="folder of the saved learners (default <recordings-dir>/learners, as the studio)",
        )


def prepare_recordings_dir(folder: Path, with_demos: bool) -> list[str]:
    """Create ``folder`` if needed. With ``with_demos`` (the default folder, not one the
    user named), a folder created here gets a copy of the bundled demonstrations, so a
    fresh studio has flights to replay and train on. Returns the ids copied (none for a
    folder that existed: deleted demos stay deleted)."""
    folder = Path(folder)
    if folder.is_dir() or not with_demos:
        folder.mkdir(parents=True, exist_ok=True)
        return []
    folder.mkdir(parents=True)
    copied = []
    for demo in sorted(bundled_recordings_dir().glob("demo-*.mcap")):
        shutil.copyfile(demo, folder / demo.name)
        copied.append(demo.name[: -len(".mcap")])
    return copied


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
        recordings_dir: where flights are recorded (DESIGN.md §4); default
            :func:`default_recordings_dir`.
        serial_port: the Arduino's serial device (``None``: none configured).
        baud: serial baud rate (115200, DESIGN.md §3).
        calibration_path: the saved RC calibration (JSON).
        allowed_hosts: ``Host`` names served besides the loopback names and ``host``
            itself (DNS-rebinding guard, DESIGN.md §5); ``"*"`` serves any. Bound
            to every interface (``0.0.0.0``, ``::``) with none given: any.
    """

    host: str = "127.0.0.1"
    port: int = 8000
    viser_port: int = 8080
    token: str | None = None
    recordings_dir: Path = field(default_factory=default_recordings_dir)
    serial_port: str | None = None
    baud: int = 115200
    calibration_path: Path = Path.home() / ".config" / "airship-studio" / "calibration.json"
    allowed_hosts: tuple[str, ...] = ()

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
        for name in self.allowed_hosts:
            if name != "*" and (not name or any(c in name for c in "/:@ ")):
                raise ValueError(f"allowed host {name!r} must be a bare host name or '*'")
        object.__setattr__(
            self, "allowed_hosts", tuple(name.lower() for name in self.allowed_hosts)
        )

    def host_allowed(self, name: str) -> bool:
        """Whether a request for ``Host`` name ``name`` (no port) is served."""
        if "*" in self.allowed_hosts or name in self.allowed_hosts:
            return True
        if is_loopback(name.removeprefix("[").removesuffix("]")) or name == self.host.lower():
            return True
        return not self.allowed_hosts and self.host in WILDCARD_HOSTS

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
