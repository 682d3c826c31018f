"""`kbs eval --cluster` against a real Ray head started here: the same records as a local eval,
an episode whose worker is killed mid-run run again to the same record, clear usage errors."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

pytest.importorskip("ray")

VENV_BIN = Path(sys.executable).parent
#: a short pour: two episodes of 6 s of sim time (they end by time, which is a record too)
EVAL = ["eval", "pour", "--goal", "5", "--runs", "2", "--seed", "3", "--max-sim-s", "6"]
#: fields of a record that are wall-clock measurements, not outcomes
WALL = {"wall_s", "duration_wall_s"}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _kbs(*args: str, **kw) -> subprocess.CompletedProcess:
    return subprocess.run(
        [str(VENV_BIN / "kbs"), *args], capture_output=True, text=True, timeout=900, **kw
    )


#: the cluster's shared secret: set alike on the head and on every client (docs/cluster.md)
TOKEN = {"RAY_AUTH_MODE": "token", "RAY_AUTH_TOKEN": os.urandom(16).hex()}


@pytest.fixture(scope="module")
def head(tmp_path_factory: pytest.TempPathFactory):
    """A one-node Ray head on a free loopback port, stopped at the end."""
    port = _free_port()
    tmp = tmp_path_factory.mktemp("ray")
    env = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0", **TOKEN}
    cmd = [
        str(VENV_BIN / "ray"), "start", "--head", f"--port={port}", "--num-cpus=2",
        "--include-dashboard=false", "--node-ip-address=127.0.0.1", f"--temp-dir={tmp}",
    ]  # fmt: skip
    started = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env)
    assert started.returncode == 0, started.stdout + started.stderr
    try:
        yield f"127.0.0.1:{port}"
    finally:
        stop = [str(VENV_BIN / "ray"), "stop", "--force"]
        subprocess.run(stop, capture_output=True, timeout=120, env=env)


def _env() -> dict[str, str]:
    return {**os.environ, **TOKEN}


def _records(path: Path) -> list[dict]:
    runs = json.loads(path.read_text())["runs"]
    return [{k: v for k, v in r.items() if k not in WALL} for r in runs]


def _episode_workers() -> list[int]:
    """PIDs of Ray workers running an episode (their process title names the task)."""
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                title = (d / "cmdline").read_bytes().replace(b"\0", b" ")
            except OSError:
                continue
            if title.startswith(b"ray::_episode"):
                out.append(int(d.name))
    return out


def test_cluster_records_are_the_local_ones_even_when_a_worker_dies(head, tmp_path: Path):
    local = tmp_path / "local.json"
    p = _kbs(*EVAL, "--jobs", "2", "--json", str(local))
    assert p.returncode in (0, 1), p.stderr  # 1: a run that ends by time is not a success
    killed: list[int] = []

    def kill_one() -> None:
        """Kill the first episode's worker once it runs (a node lost mid-episode)."""
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline and not killed:
            pids = _episode_workers()
            if pids:
                time.sleep(2.0)  # well into the episode
                os.kill(pids[0], signal.SIGKILL)
                killed.append(pids[0])
            time.sleep(0.2)

    killer = threading.Thread(target=kill_one, daemon=True)
    killer.start()
    remote = tmp_path / "remote.json"
    p = _kbs(*EVAL, "--jobs", "2", "--json", str(remote), "--cluster", head, env=_env())
    killer.join(timeout=1)
    assert p.returncode in (0, 1), p.stderr
    assert killed, "no episode worker was seen"
    assert _records(remote) == _records(local)
    assert json.loads(remote.read_text())["complete"] is True


def test_usage_errors_exit_2(tmp_path: Path):
    p = _kbs(*EVAL, "--cluster", f"127.0.0.1:{_free_port()}")
    assert p.returncode == 2 and "cannot reach the Ray cluster" in p.stderr, p.stderr
    code = (
        "import sys; sys.modules['ray'] = None; from kbs.cli import main; "
        "sys.exit(main(sys.argv[1:]))"
    )
    p = subprocess.run(
        [sys.executable, "-c", code, *EVAL, "--cluster", "local"],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert p.returncode == 2 and "--cluster needs Ray" in p.stderr, p.stderr
