"""A Ray cluster of several nodes on this machine (127.0.0.1), for tests, benchmarks and trying the
cluster path without machines: `LocalCluster(folder, nodes=2)`, then `--env.ray_address=<address>`
with `env` (its token and temp folder) in the environment.

Each node is `ray start --block` in a process group of its own, so one node can be killed (its raylet,
object store and services at once, as when a machine goes down) and `stop` ends exactly the processes
it started, never another cluster on the machine. A fresh token (Ray's token authentication) and
its logs live in `folder`, RAY_TMPDIR in a short folder of its own under /tmp.
"""

from __future__ import annotations

import contextlib
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

BIN = Path(sys.executable).parent  # the venv's `ray`
START_TIMEOUT_S = 90


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class LocalCluster:
    def __init__(self, folder: Path, nodes: int = 2, cpus_per_node: int = 1) -> None:
        folder.mkdir(parents=True, exist_ok=True)
        token = folder / "auth_token"
        token.write_text(secrets.token_hex(32))
        token.chmod(0o600)
        # Ray's sockets live under RAY_TMPDIR, and a socket path may not exceed 107 bytes: a short folder.
        self.ray_tmpdir = Path(tempfile.mkdtemp(prefix="ray-"))
        self.env = {**os.environ, "RAY_TMPDIR": str(self.ray_tmpdir), "RAY_AUTH_TOKEN_PATH": str(token),
                    "RAY_USAGE_STATS_ENABLED": "0", "RAY_worker_niceness": "0", "OMP_NUM_THREADS": "1"}  # fmt: skip
        self.folder = folder
        self.port = free_port()
        self.address = f"127.0.0.1:{self.port}"
        self.nodes: list[subprocess.Popen] = []
        head = ["--head", f"--port={self.port}", "--include-dashboard=false"]
        for n in range(nodes):
            self.nodes.append(self._start(head if n == 0 else [f"--address={self.address}"], cpus_per_node, n))

    def _start(self, role: list[str], cpus: int, n: int) -> subprocess.Popen:
        command = [str(BIN / "ray"), "start", "--block", "--node-ip-address=127.0.0.1", f"--num-cpus={cpus}",
                   "--disable-usage-stats", *role]  # fmt: skip
        with open(self.folder / f"node{n}.log", "w") as log:  # the child keeps its own copy of the descriptor
            node = subprocess.Popen(command, env=self.env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
        deadline = time.monotonic() + START_TIMEOUT_S
        while "Ray runtime started" not in (self.folder / f"node{n}.log").read_text():
            if node.poll() is not None or time.monotonic() > deadline:
                self.stop()
                raise RuntimeError(
                    f"ray node {n} did not start:\n" + (self.folder / f"node{n}.log").read_text()[-3000:]
                )
            time.sleep(0.2)
        return node

    @contextlib.contextmanager
    def driver_environment(self):
        """This process as a driver of the cluster meanwhile: its token and temp folder in os.environ."""
        keys = ("RAY_TMPDIR", "RAY_AUTH_TOKEN_PATH", "RAY_worker_niceness")
        saved = {key: os.environ.get(key) for key in keys}
        os.environ.update({key: self.env[key] for key in keys})
        try:
            yield self
        finally:
            for key, value in saved.items():
                if value is None:
                    os.environ.pop(key, None)
                else:
                    os.environ[key] = value

    def kill_node(self, n: int) -> None:
        """Kill node n and every process on it at once, as when a machine goes down."""
        os.killpg(self.nodes[n].pid, signal.SIGKILL)
        self.nodes[n].wait()

    def stop(self) -> None:
        for node in reversed(self.nodes):
            if node.poll() is None:
                os.killpg(node.pid, signal.SIGTERM)
                try:
                    node.wait(timeout=30)
                except subprocess.TimeoutExpired:
                    os.killpg(node.pid, signal.SIGKILL)
                    node.wait()
        for node in self.nodes:  # whatever is left of a node's group
            with contextlib.suppress(ProcessLookupError):
                os.killpg(node.pid, signal.SIGKILL)
        if not self.leftover_processes():
            shutil.rmtree(self.ray_tmpdir, ignore_errors=True)

    def leftover_processes(self) -> list[str]:
        return processes_of(Path(self.env["RAY_TMPDIR"]))


def processes_of(ray_tmpdir: Path) -> list[str]:
    """Live processes of the Ray instance kept in `ray_tmpdir`: any whose environment holds that
    RAY_TMPDIR (the nodes' and the actors', which Ray puts in sessions of their own); zombies waiting
    to be reaped, and this process's own children (a multiprocessing resource tracker), are not."""
    marker = f"RAY_TMPDIR={ray_tmpdir}".encode()
    alive = []
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit() or int(proc.name) == os.getpid():
            continue
        try:
            environ = (proc / "environ").read_bytes()
            state, parent = (proc / "stat").read_text().rsplit(")", 1)[1].split()[:2]
            command = (proc / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        if marker in environ.split(b"\0") and state != "Z" and int(parent) != os.getpid():
            alive.append(f"{proc.name} {command}")
    return alive
