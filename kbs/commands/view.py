"""Open a recording of a run in the Rerun viewer: an .rrd file, or a --journal file converted.

A journal (JSON lines, `kbs up --journal`) is converted on the way, so runs from before the
recording existed can be looked at: decisions, facts, proofs and counts, without the 3D world.
Without a display the web viewer is served on a local port and its URL printed (Ctrl-C ends).

Examples:
  kbs view out/demo-20261220-221000/run.rrd
  kbs view run.jsonl --save run.rrd       # convert only
  kbs view run.rrd --web --web-port 9090
  kbs view run.rrd --window 50:56         # only sim time 50-56 s (a viewer without a GPU)
  kbs view run.rrd --window 50:56 --save stage.rrd
"""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

#: The first bytes of every .rrd file (Rerun's stream header).
RRD_MAGIC = b"RRF2"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of `kbs view`."""
    from kbs.launcher import REPO

    parser.add_argument("file", type=Path, help="a recording (.rrd) or a journal (JSON lines)")
    parser.add_argument(
        "--save",
        type=Path,
        metavar="OUT.rrd",
        help="write the journal's recording (or the --window cut) there, open none",
    )
    parser.add_argument(
        "--window",
        metavar="START:END",
        help="only the rows of sim time START-END s, with the static data (kbs/record/cut.py)",
    )
    parser.add_argument("--web", action="store_true", help="serve the web viewer, print its URL")
    parser.add_argument("--web-port", type=int, default=0, help="its port (default: a free one)")
    parser.add_argument(
        "--theories",
        type=Path,
        default=REPO / "theories",
        help="theory folder for a journal's proofs (default: the repo's)",
    )


def is_rrd(path: Path) -> bool:
    """Whether a file starts as a Rerun recording does."""
    with path.open("rb") as fh:
        return fh.read(4) == RRD_MAGIC


def run(args: argparse.Namespace) -> int:
    """Open (or convert) the file; exit 2 when it is missing or neither kind of file."""
    from kbs.record.sinks import RecordingUnavailable, import_rerun

    path: Path = args.file
    if not path.is_file():
        print(f"kbs view: no such file: {path}", file=sys.stderr)
        return 2
    try:
        import_rerun()
    except RecordingUnavailable as exc:
        print(f"kbs view: {exc}", file=sys.stderr)
        return 2
    window = None
    if args.window is not None:
        from kbs.record.cut import CutError, parse_window

        try:
            window = parse_window(args.window)
        except CutError as exc:
            print(f"kbs view: {exc}", file=sys.stderr)
            return 2
    if is_rrd(path):
        if args.save and window is None:
            print(
                "kbs view: --save converts a journal or writes a --window cut; this is already "
                "a recording",
                file=sys.stderr,
            )
            return 2
        rrd = path
    else:
        from kbs.record.journal import JournalError, convert

        rrd = (args.save if window is None else None) or _temp(path)
        try:
            n = convert(path, rrd, args.theories if args.theories.is_dir() else None)
        except (JournalError, UnicodeDecodeError) as exc:
            print(f"kbs view: neither a recording (.rrd) nor a journal: {exc}", file=sys.stderr)
            return 2
        print(f"kbs view: {n} reasoning cycles of {path} recorded in {rrd}", flush=True)
    if window is not None:
        from kbs.record.cut import cut

        out = args.save or _temp(path, "-cut")
        counts = cut(rrd, out, *window)
        print(
            f"kbs view: sim time {args.window} s of {path}: {counts['kept']} rows kept, "
            f"{counts['dropped']} left out, in {out}",
            flush=True,
        )
        rrd = out
    return 0 if args.save else _open(rrd, args)


def _temp(path: Path, suffix: str = "") -> Path:
    """A fresh temporary .rrd named after ``path``."""
    return Path(tempfile.mkdtemp(prefix="kbs-view-")) / f"{path.stem}{suffix}.rrd"


def viewer_command(
    path: Path, web: bool, web_port: int, grpc_port: int, layout: Path | None = None
) -> list[str]:
    """The Rerun viewer's command line for a file (the viewer that ships in rerun-sdk), with
    a blueprint file (``.rbl``) for its layout."""
    cmd = [sys.executable, "-m", "rerun"]
    if web:  # on loopback only: a recording is nobody else's business
        cmd += ["--serve-web", "--bind", "127.0.0.1"]
        cmd += ["--web-viewer-port", str(web_port), "--port", str(grpc_port)]
    return [*cmd, str(path), *([str(layout)] if layout is not None else [])]


def _open(path: Path, args: argparse.Namespace) -> int:
    """Start the viewer on ``path`` and wait for it (the web one until Ctrl-C)."""
    from kbs.record.layout import blueprint
    from kbs.record.sinks import has_display
    from protocol.session import free_port

    web = args.web
    if not web and not has_display():
        print("kbs view: no display for the native viewer: serving the web viewer instead")
        web = True
    web_port, grpc_port = args.web_port or free_port(), free_port()
    layout = Path(tempfile.mkdtemp(prefix="kbs-view-")) / "kbs.rbl"
    blueprint().save("kbs", layout)  # the kbs layout, also for recordings made before it
    # its own process group: the viewer binary is a child of `python -m rerun`, and both go
    # when this command ends (Ctrl-C or SIGTERM), never left behind serving
    proc = subprocess.Popen(
        viewer_command(path, web, web_port, grpc_port, layout), start_new_session=True
    )
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))
    try:
        return _serve(proc, web, web_port, grpc_port)
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGTERM)
        proc.wait()


def _serve(proc: subprocess.Popen, web: bool, web_port: int, grpc_port: int) -> int:
    """Say where the web viewer is, then wait for the viewer (Ctrl-C ends)."""
    from kbs.record.sinks import web_url

    if web:
        if not _listening(web_port, proc):
            print("kbs view: the web viewer did not start", file=sys.stderr)
            return 1
        grpc = f"rerun+http://127.0.0.1:{grpc_port}/proxy"
        print(f"kbs view: web viewer at {web_url(web_port, grpc)} (Ctrl-C ends)", flush=True)
    try:
        return proc.wait()
    except KeyboardInterrupt:
        return 0


def _listening(port: int, proc: subprocess.Popen, timeout: float = 60.0) -> bool:
    """Wait until the viewer accepts connections on ``port`` (False: it exited or never did)."""
    import socket
    import time

    end = time.monotonic() + timeout
    while time.monotonic() < end and proc.poll() is None:
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return True
        time.sleep(0.1)
    return False
