"""The viewer's layout of a kbs recording: the world large, the plots, the reasoning beside it."""

from __future__ import annotations

from typing import Any

from kbs.record import SIM_TIME


def blueprint() -> Any:
    """A Rerun blueprint: the 3D world on the left; plots, decisions, facts and proof right."""
    import rerun.blueprint as rrb

    plots = rrb.Vertical(
        rrb.TimeSeriesView(origin="plots/particles", name="particles (destination, spilled, goal)"),
        rrb.TimeSeriesView(origin="plots/source", name="source tilt (deg)"),
        rrb.TimeSeriesView(
            origin="plots",
            contents=["plots/controller/**", "plots/reasoner/**"],
            name="tick and reasoning time (ms)",
        ),
    )
    reasoning = rrb.Tabs(
        rrb.GraphView(origin="reasoner/proof", name="proof"),
        rrb.TextDocumentView(origin="reasoner/facts", name="facts"),
        rrb.TextLogView(origin="reasoner", name="decisions and theory events"),
    )
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(origin="world", name="world"),
            rrb.Vertical(plots, reasoning, row_shares=[1, 1]),
            column_shares=[3, 2],
        ),
        rrb.TimePanel(timeline=SIM_TIME, state="collapsed"),
        rrb.SelectionPanel(state="hidden"),
        rrb.BlueprintPanel(state="hidden"),
        collapse_panels=False,
    )
