"""Test double of the sim service: a kinematic PR2 holding a cup of particles, in lockstep.

Publishes ``State(seq=k)``, waits for the ``Command`` answering it (re-publishing on silence),
integrates q += qd dt, and moves the welded cup with the gripper. Every command received is
printed as one line ``seq stop |qd| reason`` for the test to read. Usage:
fake_sim.py ROBOT CONNECT_EP
"""

from __future__ import annotations

import signal
import sys
import threading
from pathlib import Path

import numpy as np
import pinocchio as pin
import zenoh

from controller.model import load_robot
from protocol import Command, State, keys, try_decode
from protocol.channels import recv_within
from protocol.session import encoding, open_session, payload_bytes

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tests/controller: the state builders
from pour_states import pour_scene  # noqa: E402

DT = 0.02


def main() -> int:
    robot, endpoint = sys.argv[1:]
    model = load_robot(robot)
    q = np.zeros(model.nv)
    pose = {
        "torso_lift_joint": 0.15,
        "r_shoulder_lift_joint": 0.2,
        "r_upper_arm_roll_joint": -0.5,
        "r_elbow_flex_joint": -1.2,
        "r_wrist_flex_joint": -0.8,
        "r_shoulder_pan_joint": -0.3,
    }
    for name, v in pose.items():
        q[model.joint_names.index(name)] = v
    model.update(q)
    tool = model.tool_frames["right"]
    # The cup upright under the gripper, welded to it: its offset in the tool frame is fixed.
    cup0 = pin.SE3(np.eye(3), model.placement(tool).translation + np.array([0.0, 0.0, -0.08]))
    grasp = model.placement(tool).actInv(cup0)
    bowl = cup0.translation + np.array([0.05, 0.3, -0.3])
    rng = np.random.default_rng(0)
    local = rng.uniform(-0.8, 0.8, (140, 3)) * [0.03, 0.03, 0.06] + [0, 0, 0.08]
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    with open_session(connect=[endpoint]) as s:
        pub = s.declare_publisher(keys.state(robot))
        # every command is read, in order (a FIFO channel, read the way the services read)
        sub = s.declare_subscriber(keys.command(robot), zenoh.handlers.FifoChannel(256))
        k = 0
        while not stop.is_set():
            model.update(q)
            cup = model.placement(tool) * grasp
            quat = pin.Quaternion(cup.rotation)
            state = State(
                robot=robot,
                seq=k,
                t=k * DT,
                joint_names=list(model.joint_names),
                q=q.copy(),
                qd=np.zeros(model.nv),
                objects={
                    "cup": {"pos": list(cup.translation), "quat": [quat.w, quat.x, quat.y, quat.z]},
                    "bowl": {"pos": list(bowl), "quat": [1.0, 0.0, 0.0, 0.0]},
                },
                particles={"particles": (local @ cup.rotation.T + cup.translation).astype("<f4")},
                scene=pour_scene(),
                lockstep=True,
            )
            pub.put(state.encode(), encoding=encoding(state.SCHEMA))
            sample = recv_within(sub.handler, 0.5)
            if sample is None:
                continue  # nobody answered: publish the same state again
            cmd = try_decode(payload_bytes(sample), Command)
            if not isinstance(cmd, Command) or cmd.state_seq != k:
                continue
            q = q + np.asarray(cmd.qd) * DT
            print(k, int(cmd.stop), f"{np.linalg.norm(cmd.qd):.6f}", cmd.reason or "-", flush=True)
            k += 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
