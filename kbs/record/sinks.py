"""Where a recording goes: a native viewer, a viewer at an address, a local web viewer, a file."""

from __future__ import annotations

import dataclasses
import os
import sys
import urllib.parse
from pathlib import Path
from typing import Any

#: How to install what ``rerun`` needs, said when it is missing.
INSTALL_HINT = "rerun-sdk is not installed: scripts/setup.sh installs it (or uv sync --extra rerun)"


#: Streams the web viewer is served from, kept open after their run (their server ends with them).
SERVING: list[Any] = []


class RecordingUnavailable(RuntimeError):
    """Rerun cannot record here (not installed, no display for a native viewer, ...)."""


@dataclasses.dataclass(frozen=True)
class RerunTarget:
    """The sinks of one recording; any combination, at least one."""

    #: spawn the native viewer (falls back to ``web`` without a display)
    spawn: bool = False
    #: the gRPC address of a viewer already running (``rerun+http://HOST:PORT/proxy`` or a port)
    connect: str | None = None
    #: serve the web viewer on a local port and say its URL
    web: bool = False
    #: write an ``.rrd`` file
    save: Path | None = None

    def __bool__(self) -> bool:
        return bool(self.spawn or self.connect or self.web or self.save)


def import_rerun() -> Any:
    """The ``rerun`` module, or :class:`RecordingUnavailable` saying how to get it."""
    try:
        import rerun
    except ImportError as exc:
        raise RecordingUnavailable(INSTALL_HINT) from exc
    return rerun


def has_display() -> bool:
    """Whether a native window can open here (a display on Linux; always elsewhere)."""
    if not sys.platform.startswith("linux"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def grpc_url(address: str) -> str:
    """A viewer's gRPC URL from ``--rerun-connect``'s address: a URL, ``HOST:PORT`` or a port."""
    if "://" in address:
        return address
    host, _, port = address.rpartition(":")
    return f"rerun+http://{host or '127.0.0.1'}:{port}/proxy"


def web_url(web_port: int, grpc: str) -> str:
    """The page of the web viewer on ``web_port`` showing the stream served at ``grpc``."""
    return f"http://127.0.0.1:{web_port}/?url={urllib.parse.quote(grpc, safe='')}"


def open_stream(target: RerunTarget, name: str, say=print) -> Any:
    """A RecordingStream with the target's sinks attached; ``say`` gets the lines to tell."""
    rr = import_rerun()
    from protocol.session import free_port

    rec = rr.RecordingStream("kbs", recording_id=None, make_default=False)
    rec.send_recording_name(name)
    sinks: list[Any] = []
    web = target.web
    if target.spawn:
        if has_display():
            port = free_port()
            beside = Path(sys.executable).with_name("rerun")  # the venv's, if not on PATH
            rr.spawn(
                port=port,
                connect=False,
                hide_welcome_screen=True,
                executable_path=str(beside) if beside.exists() else None,
            )
            sinks.append(rr.GrpcSink(grpc_url(str(port))))
        else:
            say("rerun: no display for the native viewer: serving the web viewer instead")
            web = True
    if target.connect:
        sinks.append(rr.GrpcSink(grpc_url(target.connect)))
    if web:
        server = rr.GrpcServerSink(bind_ip="127.0.0.1", port=free_port())
        sinks.append(server)
    if target.save is not None:
        target.save.parent.mkdir(parents=True, exist_ok=True)
        sinks.append(rr.FileSink(str(target.save)))
    if not sinks:
        raise RecordingUnavailable("no sink: give a viewer, an address, the web viewer or a file")
    from kbs.record.layout import blueprint

    rec.set_sinks(*sinks, default_blueprint=blueprint())
    if web:
        port = free_port()
        rr.serve_web_viewer(web_port=port, open_browser=False, connect_to=server.uri)
        say(f"rerun: web viewer at {web_url(port, server.uri)}")
    if target.save is not None:
        say(f"rerun: recording to {target.save}")
    return rec
