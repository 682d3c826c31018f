"""The README's screenshot of the web viewer: a stretch of a recorded pour, drawn by headless
Chromium (software WebGL), as `tests/record/` draws its own.

A software-rendered viewer ingests a few seconds of a run a minute, so the stage is cut out first
(`kbs view --window`). Made with:

    .venv/bin/kbs up pour --theory pour_precise --goal 40 --seed 1 --lockstep --max-sim-s 90 \\
        --record /tmp/pour90.rrd
    .venv/bin/python scripts/readme_screenshot.py /tmp/pour90.rrd 79:80.5 docs/img/rerun.png \\
        --wait-s 330
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

from kbs.record.browser import screenshot
from protocol.session import free_port


def main() -> int:
    """Serve the window of the recording, wait for the page to draw it, save the PNG."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("rrd", type=Path)
    ap.add_argument("window", help="START:END in sim seconds (kbs view --window)")
    ap.add_argument("out", type=Path)
    ap.add_argument("--wait-s", type=float, default=240.0, help="time the page gets to draw")
    args = ap.parse_args()
    port = free_port()
    cmd = [sys.executable, "-m", "kbs.cli", "view", str(args.rrd), "--window", args.window]
    proc = subprocess.Popen(
        [*cmd, "--web", "--web-port", str(port)],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        assert proc.stdout is not None
        for line in proc.stdout:
            print(line, end="", flush=True)
            if "web viewer at " in line:
                url = line.split("web viewer at ", 1)[1].split()[0]
                break
        else:
            print("readme_screenshot: the viewer did not start", file=sys.stderr)
            return 1
        page = screenshot(url, args.out, wait_s=args.wait_s)
        print(f"readme_screenshot: {args.out} ({page})")
        return 0
    finally:
        proc.terminate()
        proc.wait(timeout=30)


if __name__ == "__main__":
    sys.exit(main())
