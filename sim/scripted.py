"""Scripted motions for tests and benchmarks (no reasoner, no controller): move the held
container beside the destination, then tilt it at a constant rate.

The tilt is a rotation of the joint nearest the hand whose axis is horizontal at the start pose
(the PR2's ``r_wrist_roll_joint``); its sign is chosen so that the container's axis leans
towards the destination.
"""

from __future__ import annotations

import numpy as np


def tilt_joint(world, side: str = "right") -> str:
    """The arm joint nearest the hand whose world axis is within 20 degrees of horizontal."""
    arm = world.info.robot.arm_joints[side]
    for name in reversed(arm):
        axis = world.data.xaxis[world.model.joint(name).id]
        if abs(axis[2]) < 0.34:
            return name
    raise RuntimeError(f"no joint of the {side} arm has a horizontal axis at this pose")


def tilt_of(world, container: str) -> float:
    """Angle (rad) between the container's axis and the world's vertical."""
    _, rot = world.container_pose(container)
    return float(np.arccos(np.clip(rot[2, 2], -1.0, 1.0)))


def _axis_y(world, container: str) -> float:
    return float(world.container_pose(container)[1][1, 2])


class ScriptedPour:
    """Approach to ``offset`` (m, along y, on the source's side) then tilt at ``rate`` (rad/s)
    up to ``max_tilt`` (rad) and hold. Call :meth:`command` once per control period.

    ``pivot="wrist"`` turns the wrist joint only; ``pivot="centre"`` turns the container about
    its own centre with the right arm (differential IK), as a controller would; the held pot of
    the drain scene then stays over the destination instead of swinging round the hand.
    """

    def __init__(
        self,
        world,
        offset: float = 0.2,
        rate: float = 0.4,
        max_tilt: float = 2.0,
        speed: float = 0.3,
        pivot: str = "wrist",
    ) -> None:
        self.w = world
        self.src = world.info.roles["source"]
        self.dst = world.info.roles["destination"]
        self.names = world.joint_names
        self.iy = self.names.index("base_y")
        self.itilt = self.names.index(tilt_joint(world))
        self.offset, self.rate, self.max_tilt, self.speed = offset, rate, max_tilt, speed
        side = np.sign(world.container_pose(self.src)[0][1] - world.container_pose(self.dst)[0][1])
        self.side = side or 1.0
        self.sign = self._lean_sign()
        self.pivot = pivot
        self.tilting = False

    def _lean_sign(self) -> float:
        """+1 if a positive tilt-joint speed leans the container's axis towards the destination."""
        import mujoco

        d, m = self.w.data, self.w.model
        adr = self.w.qadr[self.itilt]
        before = _axis_y(self.w, self.src)
        d.qpos[adr] += 0.05
        mujoco.mj_kinematics(m, d)
        after = _axis_y(self.w, self.src)
        d.qpos[adr] -= 0.05
        mujoco.mj_kinematics(m, d)
        # leaning towards the destination moves the axis' y component against the side
        return 1.0 if (after - before) * self.side < 0 else -1.0

    def command(self) -> np.ndarray:
        """The joint velocity command for the current state."""
        cmd = np.zeros(len(self.names))
        sp = self.w.container_pose(self.src)[0]
        dp = self.w.container_pose(self.dst)[0]
        err = dp[1] + self.side * self.offset - sp[1]
        if not self.tilting:
            cmd[self.iy] = float(np.clip(3.0 * err, -self.speed, self.speed))
            self.tilting = abs(err) < 0.003
        if self.tilting and tilt_of(self.w, self.src) < self.max_tilt:
            cmd[self.iy] = float(np.clip(3.0 * err, -self.speed, self.speed))
            if self.pivot == "centre":
                cmd += self._turn_about_centre()
            else:
                cmd[self.itilt] = self.sign * self.rate
        return cmd

    def _turn_about_centre(self) -> np.ndarray:
        """Arm speeds turning the source about its centre c, leaning towards the destination.

        With w = (side * rate, 0, 0) (about world x; z' = z + w x z dt leans the axis towards
        -side * y, the destination's side), the container frame's origin o must move with
        v = w x (o - c).
        """
        body = self.w.info.containers[self.src].body
        pos, rot = self.w.container_pose(self.src)
        centre = pos + rot[:, 2] * self.w.info.containers[self.src].height / 2
        w = np.array([self.side * self.rate, 0.0, 0.0])
        v = np.cross(w, pos - centre)
        arm = list(self.w.info.robot.arm_joints["right"])
        return frame_velocity(self.w, body, arm, v, w)

    def run(self, duration: float, period: float = 0.02, on_tick=None) -> None:
        """Drive the world for ``duration`` sim seconds."""
        end = self.w.time + duration
        while self.w.time < end - 1e-9:
            self.w.set_command(self.names, self.command())
            self.w.advance(period)
            if on_tick is not None:
                on_tick(self.w)


def frame_velocity(
    world,
    frame: str,
    joints: list[str],
    v: np.ndarray,
    w: np.ndarray | None = None,
    damping: float = 1e-3,
) -> np.ndarray:
    """Joint speeds (on ``joints``) moving a body with linear velocity ``v`` and angular ``w``.

    Damped least squares on the MuJoCo body Jacobian J (6 x k):
    qd = J^T (J J^T + damping^2 I)^-1 [v; w]. Returns a full command in ``world.joint_names``.
    """
    import mujoco

    m, d = world.model, world.data
    bid = m.body(frame).id
    jacp, jacr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
    mujoco.mj_jacBody(m, d, jacp, jacr, bid)
    idx = [world.joint_names.index(j) for j in joints]
    J = np.vstack([jacp, jacr])[:, world.dadr[idx]]
    twist = np.concatenate([v, np.zeros(3) if w is None else w])
    qd = J.T @ np.linalg.solve(J @ J.T + damping**2 * np.eye(6), twist)
    cmd = np.zeros(len(world.joint_names))
    cmd[idx] = qd
    return cmd


def tilt_program(
    world, program: tuple[tuple[float, float], ...], settle: float = 1.0, timeout: float = 12.0
) -> None:
    """Bring the source beside the destination, then tilt through ``program`` and hold still.

    ``program`` is ``(tilt (rad), rate (rad/s))`` steps: a positive rate tilts towards the
    destination until the tilt is reached, a negative one turns back (the controller's tilt-back
    at gamma is 1 rad/s). The pour turns the wrist; the draining pot turns about its centre
    (its tilt-backs as well). Each step ends at its tilt or after ``timeout`` sim seconds.
    """
    drain = "ball" in world.info.groups
    pour = ScriptedPour(
        world,
        offset=0.06 if drain else 0.2,
        rate=0.4,
        max_tilt=10.0,
        pivot="centre" if drain else "wrist",
    )
    while not pour.tilting and world.time < 10.0:
        world.set_command(world.joint_names, pour.command())
        world.advance(0.02)
    for target, rate in program:
        pour.rate = abs(rate)
        start = world.time
        while world.time - start < timeout:
            tilt = tilt_of(world, pour.src)
            if (rate > 0 and tilt >= target) or (rate < 0 and tilt <= target):
                break
            cmd = pour.command()
            if rate < 0:
                if pour.pivot == "centre":
                    cmd = np.zeros(len(world.joint_names))
                    pour.side = -pour.side  # turn the other way about the same centre
                    cmd += pour._turn_about_centre()
                    pour.side = -pour.side
                else:
                    cmd = np.zeros(len(world.joint_names))
                    cmd[pour.itilt] = -pour.sign * abs(rate)
            world.set_command(world.joint_names, cmd)
            world.advance(0.02)
    world.hold()
    world.advance(settle)
