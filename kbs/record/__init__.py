"""The Rerun recording of a run: the world, the plots and the reasoning on two timelines.

``sinks`` opens a stream (viewer, web viewer, file), ``world`` logs the robot, the scene and the
particles, ``reasoning`` the decisions, facts and proofs, ``recorder`` takes the launcher's
decoded bus messages and batches them, ``journal`` converts a ``--journal`` file, ``browser``
screenshots the web viewer. Needs the ``rerun`` extra (``rerun-sdk``); nothing else in kbs does.
"""

#: The two timelines every row is on: sim seconds, and the reasoning cycle (the facts' seq).
SIM_TIME = "sim_time"
CYCLE = "cycle"
