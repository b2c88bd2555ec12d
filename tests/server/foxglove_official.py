"""The official Foxglove JSON Schemas, taken from the npm package ``@foxglove/schemas``.

``official_schemas(workdir)`` packs the pinned release with npm (the npm registry),
checks the tarball against its published integrity, and evaluates the package's
``dist/jsonschema/index.js`` with Node.js. Run as ``python -m tests.server.foxglove_official``
from the repository root to rewrite the vendored copies in server/recording/foxglove/
(see SOURCE.md there).
"""

from __future__ import annotations

import base64
import hashlib
import json
import subprocess
import sys
import tarfile
from pathlib import Path
from typing import Any

from server.recording.schemas import FOXGLOVE_DIR

PACKAGE = "@foxglove/schemas"
VERSION = "2.1.0"
#: the registry's ``dist.integrity`` of that release
INTEGRITY = (
    "sha512-Av19oG2AdRG5k/36iR/44bRrQB8fI7B5kad1gamXg9morMzklYlhl9"
    "+s578eXCR/V8RIeUo+zoUIf1UUt6gyZQ=="
)
#: the schemas the studio writes (schemas.TOPICS), by their export name
NAMES = ("PoseInFrame", "SceneUpdate", "FrameTransforms")


def official_schemas(workdir: Path) -> dict[str, dict[str, Any]]:
    """export name → schema object of ``@foxglove/schemas@VERSION`` (see the module doc)."""
    out = subprocess.run(
        ["npm", "pack", f"{PACKAGE}@{VERSION}", "--silent", "--pack-destination", str(workdir)],
        check=True, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    tarball = workdir / out.stdout.strip().splitlines()[-1]
    digest = base64.b64encode(hashlib.sha512(tarball.read_bytes()).digest()).decode()
    if f"sha512-{digest}" != INTEGRITY:
        raise RuntimeError(f"{tarball.name} does not match the published integrity")
    with tarfile.open(tarball) as tar:
        tar.extractall(workdir, filter="data")
    script = (
        "const s = require(process.argv[1]); const out = {};"
        "for (const n of process.argv.slice(2)) out[n] = s[n];"
        "process.stdout.write(JSON.stringify(out));"
    )
    index = workdir / "package" / "dist" / "jsonschema" / "index.js"
    done = subprocess.run(["node", "-e", script, str(index), *NAMES], check=True,
                          capture_output=True, text=True, timeout=60)  # fmt: skip
    schemas: dict[str, dict[str, Any]] = json.loads(done.stdout)
    return schemas


def vendored_text(schema: dict[str, Any]) -> str:
    """How a schema is stored in server/recording/foxglove/ (2-space indent, newline)."""
    return json.dumps(schema, indent=2, ensure_ascii=False) + "\n"


if __name__ == "__main__":
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        for name, schema in official_schemas(Path(tmp)).items():
            (FOXGLOVE_DIR / f"{name}.json").write_text(vendored_text(schema), "utf-8")
            print(f"wrote {FOXGLOVE_DIR / name}.json", file=sys.stderr)
