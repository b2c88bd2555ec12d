"""Where a sweep runs: an embedded Ray started for it, or an existing cluster (DESIGN.md §8).

The embedded runtime (:func:`ray_runtime` without an address): a Ray head node
(:func:`start_head`) of ``num_cpus`` the machine's cores, a :data:`OBJECT_STORE_BYTES`
object store, no dashboard (nor its head process), no log monitor and no autoscaler
monitor (a sweep reads no worker output, submits no jobs and its cluster never grows),
workers at the sweep's own niceness (:data:`WORKER_NICENESS`), no prestarted workers
(:data:`SYSTEM_CONFIG`), in a fresh temporary folder; the sweep's driver joins it and
:mod:`server.learning.ray_reaper` ends every Ray process if the sweep's process dies. With
``address`` / ``RAY_ADDRESS`` the sweep's driver joins that cluster and leaves it running.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import uuid
from collections.abc import Iterator
from typing import Any

#: the embedded runtime's object store, bytes (trials pass only the demonstrations)
OBJECT_STORE_BYTES = 200 * 1024**2
#: the embedded runtime's workers' niceness above the sweep's process: 0, the trials run
#: as the same trials in process would (Ray's default, 15, has them yield the cores to
#: every other job on a shared machine)
WORKER_NICENESS = 0
#: the embedded runtime's Ray system settings: workers at :data:`WORKER_NICENESS`, and none
#: prestarted (Ray starts one idle worker per CPU for tasks, which the sweep's trial actors never
#: use: they each take a fresh worker, so the idle ones only spend CPU while the sweep starts)
SYSTEM_CONFIG = {
    "worker_niceness": WORKER_NICENESS,
    "enable_worker_prestart": False,
    "prestart_worker_first_driver": False,
}
#: the embedded runtime's temporary folder: this prefix, the sweep process's pid, a random tag
TEMP_PREFIX = "/tmp/ray-as-"


@contextlib.contextmanager
def ray_runtime(address: str | None = None) -> Iterator[str]:
    """Ray for one sweep; yields where it runs (``local`` or the cluster's address).

    ``address`` (else ``RAY_ADDRESS``): connect to that cluster. Neither: start an
    embedded runtime in a fresh temporary folder, with :mod:`server.learning.ray_reaper`
    watching this process, and stop it after (its processes killed whatever happens)."""
    import ray

    address = address or os.environ.get("RAY_ADDRESS") or None
    if address:
        ray.init(address=address, log_to_driver=False, logging_level="error")
        try:
            yield address
        finally:
            ray.shutdown()
        return
    temp_dir = f"{TEMP_PREFIX}{os.getpid()}-{uuid.uuid4().hex[:8]}"
    reaper = subprocess.Popen(
        [sys.executable, "-m", "server.learning.ray_reaper", str(os.getpid()), temp_dir],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        start_new_session=True,
        env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)},
    )
    assert reaper.stdout is not None
    reaper.stdout.readline()  # "ready": Ray's processes, started now, are noted as new
    head: Any = None
    try:
        head = start_head(temp_dir)
        ray.init(address=head.address, log_to_driver=False, logging_level="error")
        yield "local"
    finally:
        with contextlib.suppress(Exception):
            ray.shutdown()
        if head is not None:  # as ray.shutdown does for the head ray.init started
            with contextlib.suppress(Exception):
                head.destroy_external_storage()
                head.kill_all_processes(check_alive=False, allow_graceful=True)
        assert reaper.stdin is not None
        reaper.stdin.close()
        with contextlib.suppress(subprocess.TimeoutExpired):
            reaper.wait(10.0)


def start_head(temp_dir: str) -> Any:
    """The embedded runtime's head node (``ray._private.node.Node``, as ``ray.init`` starts
    one, but without the log monitor, the autoscaler monitor and the dashboard's head
    process, which ``ray.init`` does not let a caller leave out: a sweep reads no worker
    output, never grows its cluster and submits no jobs; each is a process of its own with
    its own imports, CPU on the trials' cores)."""
    from ray._common.usage import usage_lib
    from ray._private.authentication.authentication_token_setup import (
        ensure_token_if_auth_enabled,
    )
    from ray._private.node import Node
    from ray._private.parameter import RayParams

    ensure_token_if_auth_enabled(SYSTEM_CONFIG, create_token_if_missing=True)  # as ray.init
    usage_lib.set_usage_stats_enabled_via_env_var(False)  # does
    params = RayParams(
        num_cpus=os.cpu_count() or 1,
        object_store_memory=OBJECT_STORE_BYTES,
        include_dashboard=False,
        include_log_monitor=False,
        no_monitor=True,
        temp_dir=temp_dir,
        _system_config=SYSTEM_CONFIG,
    )

    class LeanNode(Node):  # type: ignore[misc]
        def start_api_server(self, **_: Any) -> None:
            """No dashboard head (``include_dashboard=False`` still starts a minimal one)."""

    return LeanNode(
        params, head=True, shutdown_at_exit=False, spawn_reaper=True, ray_init_cluster=True
    )


def exit_on_sigterm() -> None:
    """SIGTERM (a cancelled job, a stopping server) ends this process at once; the reaper
    then ends the embedded runtime."""

    def die(signum: int, frame: Any) -> None:
        os._exit(128 + signum)

    signal.signal(signal.SIGTERM, die)
