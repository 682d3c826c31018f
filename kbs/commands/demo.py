"""The closed-loop pouring demo: `kbs up pour` with the defaults, plus a short report.

Runs the PR2 pouring 40 particles (lockstep, seed 0), prints the live trace and the outcome, and
writes a folder with a rendered GIF of the run and a still of it (when offscreen rendering
works), the fill level over time with the active primitives, and the reasoning graph at the
paper's three stages (approach, pouring, goal reached) as SVG.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path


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
    add_toggle(parser, "--video", "render a GIF of the run and a still of it")


def run(args: argparse.Namespace) -> int:
    """Run the demo; exit 0 when the pour succeeded."""
    from kbs.commands.common import scene_from_args
    from kbs.commands.up import config_from_args, print_event
    from kbs.launcher import REPO, Launcher
    from kbs.outcome import format_outcome, summarize
    from kbs.report import plot_fill, write_graphs

    scene = scene_from_args("demo", "pour", args)
    if isinstance(scene, int):
        return scene
    out = args.out or REPO / "out" / f"demo-{time.strftime('%Y%m%d-%H%M%S')}"
    out.mkdir(parents=True, exist_ok=True)
    if args.video:  # a GIF needs no ffmpeg; OSMesa renders ~3 frames/s, so 2 fps
        args.record = str((out / "pour.gif").resolve())
    cfg = config_from_args(args, "pour", scene)
    if args.video:
        cfg.extra_sim_args = ("--record-fps", "2")
    print(f"kbs demo: the PR2 pours with theory {cfg.theory_name}; report in {out}", flush=True)
    result = Launcher(cfg, None if args.quiet else print_event).run()
    rec = summarize("pour", cfg.goal, result, scene)
    print(format_outcome("pour", rec), flush=True)
    (out / "outcome.json").write_text(json.dumps({**rec, "decisions": result.decisions}, indent=2))
    if result.series:
        plot_fill(out / "fill.png", result, rec["goal"], f"pour, theory {cfg.theory_name}")
    graphs = write_graphs(out, cfg.theories_dir, cfg.theory_name, result.decisions)
    _poster(out / "pour.gif", out / "frame.png")
    print(f"report: {out}")
    for p in sorted(out.iterdir()):
        print(f"  {p.name}")
    if len(graphs) < 3:
        print(f"  (only {len(graphs)} of the three stages were reached)")
    return 0 if rec["success"] else 1


def _poster(gif: Path, png: Path) -> None:
    """Save the frame two thirds into the video (the cup pouring) as a PNG."""
    if not gif.exists() or gif.stat().st_size == 0:
        print(f"  (no video: {gif.name} was not written; see the sim log)")
        return
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(gif) as im:
            im.seek(max(0, int(getattr(im, "n_frames", 1) * 2 / 3) - 1))
            im.convert("RGB").save(png)
    except (UnidentifiedImageError, OSError) as exc:
        print(f"  (no still: {exc})")
