"""The sim service: publish ``State`` every control period, apply the latest ``Command``.

- lockstep: publish ``State(seq=k)``, then advance one control period only when a command with
  ``state_seq == k`` has arrived (a refused one counts: the robot holds still for that period).
  While waiting, the same state is published again every ``republish`` wall seconds, so a
  controller that subscribed late still gets it (answer each ``seq`` once; repeats carry the
  same ``seq``).
- realtime: advance at the wall clock's pace, applying whatever command arrived last. A command
  watchdog brings the robot to rest (zero joint velocity, which the sim's actuators hold) once
  no command has arrived for ``command_timeout`` wall seconds (a dead or stalled controller),
  logs it and publishes ``SimStatus(watchdog=True)`` on ``kbs/<robot>/sim/status``; the next
  command moves the robot again and clears it. It arms at the first command (the robot is at
  rest until then) and is off in lockstep, where the sim waits for every command anyway.

A command is refused (logged with its reason, robot stopped) when it does not decode, names
another robot, unknown joints, or carries NaN/inf or speeds far above the joint limits. A
command whose ``epoch`` is set and is not this sim's (it answers another sim's states: a foreign
controller, a replay) is ignored: it answers no state, moves nothing and does not feed the
watchdog (logged once a second).
Liveliness token ``kbs/alive/sim/<robot>``. SIGTERM/SIGINT end the loop; the session is closed by
the caller's ``with``. Commands are read from a Zenoh FIFO channel on the main loop, in the order
they came (``protocol.channels``): none may be dropped or reordered, in lockstep least of all.
"""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import zenoh

from protocol.channels import drain, recv_within
from protocol.session import payload_bytes
from sim.world import CommandError, World

log = logging.getLogger("kbs.sim")

#: Commands waiting to be read. The main loop takes every waiting command each control period
#: (realtime) or as soon as it comes (lockstep: one command per state), so a handful at most
#: wait; a full FIFO would block Zenoh's receiving thread, so it is sized far above that.
COMMAND_FIFO = 1024
#: States the sim must have published since the last command before the watchdog may hold the
#: robot (besides the timeout): a controller cannot answer a state that was not yet sent.
WATCHDOG_STATES = 2


@dataclass
class ServiceOptions:
    """How the service runs."""

    robot: str
    lockstep: bool = True
    rate: float = 50.0  # control periods per sim second
    republish: float = 0.5  # lockstep: wall seconds between repeats of an unanswered state
    max_time: float = 0.0  # sim seconds to run (0: until stopped)
    exit_on_done: bool = False
    speed: float = 1.0  # realtime: sim seconds per wall second
    #: realtime: wall seconds without a command before the robot is brought to rest (0: never)
    command_timeout: float = 0.1


def plain(value: Any) -> Any:
    """Recursively turn numpy scalars/arrays and tuples into msgpack-friendly Python values."""
    if isinstance(value, dict):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return value


def scene_description(world: World) -> dict[str, Any]:
    """The static part of ``State.scene``: task, roles, container geometry, held objects."""
    info = world.info
    containers = {name: c.describe() for name, c in info.containers.items()}
    if "board" in info.params:
        containers["board"] = {"body": "board", "kind": "board", **info.params["board"]}
    substance = "cubes" if "cubes" in info.groups else "particles"
    return plain(
        {
            "task": info.name,
            "roles": dict(info.roles),
            "containers": containers,
            "held": dict(info.held),
            "tool_frames": dict(info.robot.tool_frames),
            "substance": substance,
            "counts": {g: len(b) for g, b in info.groups.items()},
            "goal": info.params.get("goal", 0),
            "params": info.params,
            "statics": static_geoms(world),
        }
    )


def static_geoms(world: World) -> list[dict[str, Any]]:
    """The world's fixed boxes and cylinders outside the containers (the table, obstacles).

    For viewers (``kbs up --rerun``): ``{"name", "type": box|cylinder, "size" (MuJoCo's
    half sizes), "pos", "quat" [w, x, y, z], "rgba"}`` in the world; the controller reads none.
    """
    import mujoco

    m, d = world.model, world.data
    kinds = {int(mujoco.mjtGeom.mjGEOM_BOX): "box", int(mujoco.mjtGeom.mjGEOM_CYLINDER): "cylinder"}
    skip = {c.body for c in world.info.containers.values()}
    out: list[dict[str, Any]] = []
    for g in range(m.ngeom):
        b = int(m.geom_bodyid[g])
        kind = kinds.get(int(m.geom_type[g]))
        body = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b) or ""
        if kind is None or b == 0 or m.body_parentid[b] != 0 or m.body_jntnum[b] > 0:
            continue
        if body in skip:
            continue
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, d.geom_xmat[g])
        out.append(
            {
                "name": mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or f"{body}_{g}",
                "type": kind,
                "size": m.geom_size[g].tolist(),
                "pos": d.geom_xpos[g].tolist(),
                "quat": quat.tolist(),
                "rgba": m.geom_rgba[g].tolist(),
            }
        )
    return out


def make_state(world: World, seq: int, lockstep: bool, scene: dict[str, Any]):
    """The ``State`` message of the world now (particle positions as float32 (n, 3))."""
    from protocol import State

    return State(
        robot=world.info.robot.name,
        seq=seq,
        t=world.time,
        joint_names=list(world.joint_names),
        q=world.q(),
        qd=world.qd(),
        objects=world.objects(),
        particles={g: world.positions(g).astype(np.float32) for g in world.info.groups},
        scene=scene,
        measures=world.measures(),
        lockstep=lockstep,
        epoch=EPOCH,
        contacts=world.contacts(),
    )


#: This sim run's ``State.epoch``, new at each start (OS entropy, not the seeded world's RNG): a
#: controller follows a restarted sim and refuses states of a foreign publisher or a replay.
EPOCH = np.random.default_rng().bytes(8).hex()


def _state_seq_of(payload: bytes) -> int | None:
    """The ``state_seq`` of a command that failed validation (NaN, wrong shape), if readable.

    In lockstep a refused command still answers its state (the robot holds still for that
    period), so a controller that sent a bad value is not left waiting forever.
    """
    import msgpack

    try:
        obj = msgpack.unpackb(payload, raw=False)
    except Exception:  # not msgpack at all
        return None
    seq = obj.get("state_seq") if isinstance(obj, dict) else None
    return seq if isinstance(seq, int) and not isinstance(seq, bool) else None


class SimService:
    """Owns the world, the publisher, the command subscriber and the liveliness token."""

    def __init__(
        self, world: World, session: Any, opts: ServiceOptions, recorder=None, viewer=None
    ):
        from protocol import keys
        from protocol.session import encoding

        self.world, self.opts, self.recorder, self.viewer = world, opts, recorder, viewer
        self.stop_event = threading.Event()
        self.scene = scene_description(world)
        self.period = 1.0 / opts.rate
        self.seq = 0
        self.answered = -1  # last state seq a command answered
        self.done = False
        self.refused = 0
        self.watchdog = False  # realtime: the robot is held still for want of commands
        #: wall time (monotonic) of the last command of this sim's epoch and robot: the
        #: watchdog's clock (a foreign or unreadable command does not keep the robot moving)
        self._last_command: float | None = None
        self.foreign = 0  # commands of another epoch, ignored
        self._foreign_logged = -1e9
        self._seq_at_command = 0  # the state seq when the last command came
        self._status_pub = session.declare_publisher(
            keys.sim_status(opts.robot), encoding=encoding("kbs.SimStatus")
        )
        self._state_pub = session.declare_publisher(
            keys.state(opts.robot), encoding=encoding("kbs.State")
        )
        self._cmd_sub = session.declare_subscriber(
            keys.command(opts.robot), zenoh.handlers.FifoChannel(COMMAND_FIFO)
        )
        self._token = session.liveliness().declare_token(keys.alive("sim", opts.robot))

    # --- commands -----------------------------------------------------------------------------

    def _apply(self, payload: bytes) -> int | None:
        """Decode and apply one command; return the state seq it answers (None if unreadable)."""
        from protocol import Command, try_decode

        msg = try_decode(payload, Command)
        if not isinstance(msg, Command):
            seq = _state_seq_of(payload)
            stale = self.opts.lockstep and seq is not None and seq != self.seq
            self._refuse(f"undecodable command ({msg.code}: {msg})", hold=not stale)
            return seq
        if msg.epoch and msg.epoch != EPOCH:  # answers another sim's states: not ours to apply
            self.foreign += 1
            now = time.monotonic()
            if now - self._foreign_logged >= 1.0:
                self._foreign_logged = now
                log.warning(
                    "ignored a command of epoch %r, not this sim's (%d so far)",
                    msg.epoch,
                    self.foreign,
                )
            return None
        if self.opts.lockstep and msg.state_seq != self.seq:
            log.debug("ignored a command for state %d (now %d)", msg.state_seq, self.seq)
            return None
        if msg.robot != self.opts.robot:
            self._refuse(f"command for robot {msg.robot!r}, this sim runs {self.opts.robot!r}")
            return msg.state_seq
        self._last_command, self._seq_at_command = time.monotonic(), self.seq
        if msg.stop or msg.done:
            self.world.hold()
            self.done = self.done or msg.done
            return msg.state_seq
        try:
            self.world.set_command(list(msg.joint_names), np.asarray(msg.qd, dtype=float))
        except CommandError as exc:
            self._refuse(str(exc))
        return msg.state_seq

    def _refuse(self, reason: str, hold: bool = True) -> None:
        """Log a refused command; stop the robot unless it answered an older state."""
        self.refused += 1
        if hold:
            self.world.hold()
        log.warning("command refused%s: %s", ", robot holds still" if hold else "", reason)

    def _handle(self, payload: bytes) -> bool:
        """Apply one command; True if it answers the current state."""
        seq = self._apply(payload)
        return seq is not None and seq == self.seq

    def _drain(self) -> bool:
        """Apply every waiting command in order; True if one answered the current state."""
        hit = False
        for sample in drain(self._cmd_sub.handler):
            hit = self._handle(payload_bytes(sample)) or hit
        return hit

    # --- command watchdog (realtime) ----------------------------------------------------------

    def _watch_commands(self) -> None:
        """Hold the robot still when commands stopped coming; release on the next one.

        Stale means ``command_timeout`` wall seconds and at least ``WATCHDOG_STATES`` states
        published since the last command: a sim slowed down by a loaded machine, publishing a
        state less often than the timeout, cannot expect commands more often than states.
        """
        timeout = self.opts.command_timeout
        if self.opts.lockstep or timeout <= 0 or self._last_command is None:
            return
        age = time.monotonic() - self._last_command
        unanswered = self.seq - self._seq_at_command
        if self.watchdog and unanswered == 0:
            self.watchdog = False
            log.info(
                "command watchdog: commands again at t=%.2f s, robot released", self.world.time
            )
            self.publish_status("commands again", age)
        elif not self.watchdog and age >= timeout and unanswered >= WATCHDOG_STATES:
            if self.done:
                return
            self.watchdog = True
            self.world.hold()
            reason = f"no command for {timeout:.2f} s: robot held still"
            log.warning("command watchdog at t=%.2f s: %s", self.world.time, reason)
            self.publish_status(reason, age)

    def publish_status(self, reason: str, age: float = 0.0) -> None:
        """Publish the sim's status (the watchdog's state) now."""
        from protocol import SimStatus, encode

        msg = SimStatus(
            robot=self.opts.robot,
            seq=self.seq,
            t=self.world.time,
            watchdog=self.watchdog,
            reason=reason,
            command_timeout=0.0 if self.opts.lockstep else self.opts.command_timeout,
            command_age=max(0.0, age),
        )
        try:
            self._status_pub.put(encode(msg))
        except Exception as exc:  # a status must never stop the physics
            log.warning("could not publish the sim status: %s", exc)

    # --- loop ---------------------------------------------------------------------------------

    def publish(self) -> None:
        """Publish the current state."""
        from protocol import encode

        self._state_pub.put(
            encode(make_state(self.world, self.seq, self.opts.lockstep, self.scene))
        )

    def _advance(self) -> None:
        seen = len(self.world.leak_log)
        self.world.advance(self.period)
        self.seq += 1
        for t, group, index, reason in self.world.leak_log[seen:]:
            # A physics failure the outcome only counts; the log says which body, when and how.
            log.warning("leak: %s %d %s at t=%.3f s", group, index, reason, t)
        if self.recorder is not None:
            self.recorder.maybe_capture()
        if self.viewer is not None:
            self.viewer.sync()

    def _finished(self) -> bool:
        if self.opts.max_time and self.world.time >= self.opts.max_time - 1e-9:
            return True
        return self.opts.exit_on_done and self.done

    def run(self) -> int:
        """Serve until stopped, ``max_time`` or (with ``exit_on_done``) a done command."""
        log.info(
            "sim %s %s: %d joints, %s mode, %.0f Hz",
            self.world.info.name,
            self.opts.robot,
            len(self.world.joint_names),
            "lockstep" if self.opts.lockstep else "realtime",
            self.opts.rate,
        )
        if self.recorder is not None:
            self.recorder.maybe_capture()
        self.publish_status("running")
        self.publish()
        wall0, sim0 = time.monotonic(), self.world.time
        last_pub = time.monotonic()
        while not self.stop_event.is_set() and not self._finished():
            if self.opts.lockstep:
                sample = recv_within(self._cmd_sub.handler, 0.05)
                if sample is None:
                    if time.monotonic() - last_pub > self.opts.republish:
                        self.publish()
                        last_pub = time.monotonic()
                    continue
                hit = self._handle(payload_bytes(sample))
                if not (self._drain() or hit):
                    continue
            else:
                self._drain()
                self._watch_commands()
                lag = (self.world.time - sim0) / self.opts.speed - (time.monotonic() - wall0)
                if lag > 0:
                    self.stop_event.wait(lag)
            self._advance()
            self.publish()
            last_pub = time.monotonic()
        log.info(
            "sim stopped at t=%.2f s, seq %d, measures %s",
            self.world.time,
            self.seq,
            self.world.measures(),
        )
        return 0

    def close(self) -> None:
        """Undeclare the publisher, subscriber and token (the session is closed by its owner)."""
        for ent in (self._cmd_sub, self._state_pub, self._status_pub, self._token):
            try:
                ent.undeclare()
            except Exception:  # closing must not fail
                pass
