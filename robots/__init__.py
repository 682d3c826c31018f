"""One robot description for the sim (MuJoCo) and the controller (pinocchio).

``robot_spec(name)`` gives a :class:`RobotSpec` whose ``urdf_path`` is the one processed URDF both
engines load. Pure Python (xml + numpy): neither MuJoCo nor pinocchio is imported here.

- :mod:`robots.spec`: the spec and the one set of limits;
- :mod:`robots.registry`: the example-robot-data sources and ``robot_spec``;
- :mod:`robots.urdf`: the URDF rewriting;
- :mod:`robots.cache`: where the processed URDF lives and how it is reused.
"""

from __future__ import annotations

from robots.registry import ROBOTS, robot_spec, robots_dir
from robots.spec import BASE_JOINTS, RobotSpec

__all__ = ["BASE_JOINTS", "ROBOTS", "RobotSpec", "robot_spec", "robots_dir"]
