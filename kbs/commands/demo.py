"""The closed-loop pouring demo: `kbs up pour` with the defaults, plus a short report.

Runs the PR2 pouring 40 particles (lockstep, seed 0), prints the live trace and the outcome, and
writes a folder with a Rerun recording of the run (``run.rrd``; ``kbs view`` opens it), a video
of it (MP4 where ffmpeg is, else a GIF; 960x540 at 10 fps) and a still of it (when offscreen
rendering works), the fill level over time with the active primitives, and the reasoning graph
at the paper's three stages (approach, pouring, goal reached) as SVG.
"""

from __future__ import annotations

import argparse
import json
import shutil
import time
from pathlib import Path

#: The video's frame rate (frames per second of sim time) and size.
VIDEO_FPS, VIDEO_SIZE = 10, "960x540"


def parents() -> list[argparse.ArgumentParser]:
    """The shared flags of `kbs up`, with its clock default (lockstep unless --view)."""
    from kbs.commands.up import parents as up_parents

    return up_parents()


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of `kbs demo`: those of `kbs up`, plus the report folder."""
    from kbs.commands.common import add_toggle
    from kbs.commands.up import add_run_arguments

    add_run_arguments(parser)
    parser.add_argument("--out", type=Path, help="report folder (default: out/demo-<time>)")
    add_toggle(parser, "--video", "render a video of the run (MP4 or GIF) and a still of it")


def run(args: argparse.Namespace) -> int:
    """Run the demo; exit 0 when the pour succeeded."""
    from kbs.commands.common import scene_from_args
    from kbs.commands.up import (
        check_rerun,
        config_from_args,
        keep_serving,
        print_events,
        say_rule_changes,
    )
    from kbs.launcher import REPO, Launcher
    from kbs.outcome import format_outcome, summarize
    from kbs.report import plot_fill, write_graphs

    scene = scene_from_args("demo", "pour", args)
    if isinstance(scene, int):
        return scene
    out = args.out or REPO / "out" / f"demo-{time.strftime('%Y%m%d-%H%M%S')}"
    out.mkdir(parents=True, exist_ok=True)
    video = out / ("pour.mp4" if shutil.which("ffmpeg") else "pour.gif")
    if args.video:  # MP4 where ffmpeg is; a GIF needs none
        args.record = str(video.resolve())
    if args.rrd is None and _has_rerun():
        args.rrd = out / "run.rrd"
    cfg = config_from_args(args, "pour", scene)
    if args.video:
        cfg.extra_sim_args = ("--record-fps", str(VIDEO_FPS), "--record-size", VIDEO_SIZE)
    if not check_rerun(cfg, "kbs demo"):
        return 2
    print(f"kbs demo: the PR2 pours with theory {cfg.theory_name}; report in {out}", flush=True)
    result = Launcher(cfg, print_events(args)).run()
    rec = summarize("pour", cfg.goal, result, scene)
    if not args.quiet:
        say_rule_changes(result)
    print(format_outcome("pour", rec), flush=True)
    (out / "outcome.json").write_text(json.dumps({**rec, "decisions": result.decisions}, indent=2))
    if result.series:
        plot_fill(out / "fill.png", result, rec["goal"], f"pour, theory {cfg.theory_name}")
    graphs = write_graphs(out, cfg.theories_dir, cfg.theory_name, result.decisions)
    if args.video:
        _poster(video, out / "frame.png")
    print(f"report: {out}")
    for p in sorted(out.iterdir()):
        print(f"  {p.name}")
    if len(graphs) < 3:
        print(f"  (only {len(graphs)} of the three stages were reached)")
    if cfg.rerun is not None and cfg.rerun.save is not None and cfg.rerun.save.exists():
        print(f"open the recording: .venv/bin/kbs view {cfg.rerun.save}")
    elif not _has_rerun():
        print("  (no run.rrd: rerun-sdk is not installed; scripts/setup.sh installs it)")
    keep_serving(cfg)
    return 0 if rec["success"] else 1


def _has_rerun() -> bool:
    """Whether rerun-sdk is installed (the demo then records run.rrd)."""
    import importlib.util

    return importlib.util.find_spec("rerun") is not None


def _poster(video: Path, png: Path) -> None:
    """Save the frame two thirds into the video (the cup pouring) as a PNG."""
    if not video.exists() or video.stat().st_size == 0:
        print(f"  (no video: {video.name} was not written; see the sim log)")
        return
    if video.suffix == ".mp4":
        _mp4_poster(video, png)
        return
    gif = video
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(gif) as im:
            im.seek(max(0, int(getattr(im, "n_frames", 1) * 2 / 3) - 1))
            im.convert("RGB").save(png)
    except (UnidentifiedImageError, OSError) as exc:
        print(f"  (no still: {exc})")


def _mp4_poster(mp4: Path, png: Path) -> None:
    """The MP4's frame two thirds in, by ffmpeg (which wrote it)."""
    import subprocess

    probe = subprocess.run(
        ["ffmpeg", "-i", str(mp4)], capture_output=True, text=True, check=False
    ).stderr
    seconds = 0.0
    for part in probe.split("Duration: ")[1:2]:
        h, m, s = part.split(",")[0].split(":")
        seconds = int(h) * 3600 + int(m) * 60 + float(s)
    cmd = ["ffmpeg", "-y", "-loglevel", "error", "-ss", f"{seconds * 2 / 3:.2f}", "-i", str(mp4)]
    if subprocess.run([*cmd, "-frames:v", "1", str(png)], check=False).returncode != 0:
        print(f"  (no still: ffmpeg could not read {mp4.name})")
