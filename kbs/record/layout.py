"""The viewer's layout of a kbs recording: the world large, the plots, the reasoning beside it."""

from __future__ import annotations

from typing import Any

from kbs.record import SIM_TIME

#: Where the 3D view looks from, and at: every scene puts its destination at the world origin
#: on a table about 0.6 m high (sim/scenes), the robot behind it facing +x; from here, in front
#: of the robot and to its right, a metre away, single particles and spills are visible.
EYE_POSITION = (0.75, -0.6, 1.1)
EYE_TARGET = (-0.1, 0.0, 0.72)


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
            rrb.Spatial3DView(
                origin="world",
                name="world",
                eye_controls=rrb.EyeControls3D(
                    position=EYE_POSITION, look_target=EYE_TARGET, eye_up=(0.0, 0.0, 1.0)
                ),
            ),
            rrb.Vertical(plots, reasoning, row_shares=[1, 1]),
            column_shares=[3, 2],
        ),
        rrb.TimePanel(timeline=SIM_TIME, state="collapsed"),
        rrb.SelectionPanel(state="hidden"),
        rrb.BlueprintPanel(state="hidden"),
        collapse_panels=False,
    )
