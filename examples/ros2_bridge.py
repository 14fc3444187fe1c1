"""A minimal ROS 2 bridge: tracked people in, predicted QTC relations out, through `masi stream`.

The node subscribes to

- ``/people`` (``people_msgs/msg/People``: one ``Person`` per track, ``name`` the tracker's
  id, ``position`` in the frame of ``header.frame_id``, e.g. ``map``), and
- ``/odom`` (``nav_msgs/msg/Odometry``, optional): the robot's pose in the same frame, so
  that the robot is an agent of the clusters (id ``robot``),

sends every People message as one JSON line to a ``masi stream`` child process and publishes
each answer, the JSON line as it is, on ``/masi/predictions`` (``std_msgs/msg/String``), logging
its summary ("pedestrian:12 approaches robot, reaches < 1.2 m in about 2.4 s"). The ROS side
never imports torch: the model runs in the child, which answers every frame with exactly one
line (an ``{"error": ...}`` line for a frame it cannot use), so the bridge reads one line per
line it writes. With ``--local`` the positions are in the robot's frame (``base_link``) and the
odometry pose moves them to the world (masi's ``to_world``). The answer comes back in the
subscription's callback: with rclpy's single-threaded executor a message arriving meanwhile
waits, so a tracker faster than the model should be throttled upstream (or predict for fewer
egos).

Run (a sourced ROS 2 workspace with the ``people_msgs`` package; masi installed with the
``model`` extra for the ``masi`` command):

    python examples/ros2_bridge.py --model runs/demo --egos robot

This file is an example, not an installed module: only :class:`MasiStream` and :func:`frame`
(plain Python, tested in ``tests/test_examples.py`` against a recorded scene) run without ROS.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
from collections.abc import Iterable, Sequence
from typing import Any


def frame(
    stamp_s: float,
    people: Iterable[tuple[Any, float, float]],
    robot_pose: tuple[float, float, float] | None = None,
    *,
    local: bool = False,
) -> dict[str, Any]:
    """One ``masi stream`` input line: ``people`` as (id, x, y); the robot at ``robot_pose``
    (x, y, yaw in the world) joins as "robot"; with ``local``, (x, y) are robot-local and the
    pose moves them to the world."""
    agents = [{"id": i, "x": float(x), "y": float(y)} for i, x, y in people]
    out: dict[str, Any] = {"t": float(stamp_s), "agents": agents}
    if robot_pose is not None:
        if local:
            out["pose"] = [float(v) for v in robot_pose]  # masi adds the robot itself
        else:
            x, y, _ = robot_pose
            agents.append({"id": "robot", "x": float(x), "y": float(y), "kind": "robot"})
    return out


def yaw(qx: float, qy: float, qz: float, qw: float) -> float:
    """The yaw (rotation about z, radians) of a quaternion."""
    return math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))


class MasiStream:
    """A ``masi stream`` child process: :meth:`send` one frame, get its answer."""

    def __init__(self, args: Sequence[str], command: Sequence[str] = ("masi",)) -> None:
        self.proc = subprocess.Popen(
            [*command, "stream", *args],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=sys.stderr,
            text=True,
            bufsize=1,
        )

    def send(self, data: dict[str, Any]) -> dict[str, Any]:
        """Write one frame, read its one answer (predictions, or {"error": ...})."""
        assert self.proc.stdin is not None and self.proc.stdout is not None
        try:
            self.proc.stdin.write(json.dumps(data) + "\n")
            self.proc.stdin.flush()
        except OSError:  # BrokenPipeError: the child has exited
            line = ""
        else:
            line = self.proc.stdout.readline()
        if not line:
            raise RuntimeError(f"masi stream exited (code {self.proc.poll()}); see its stderr")
        return json.loads(line)

    def close(self) -> None:
        """End the child: close its input (it finishes the frame in hand), then wait; one that
        does not end within 30 s is killed."""
        if self.proc.stdin is not None:
            try:
                self.proc.stdin.close()
            except OSError:  # the child has exited: nothing to flush to
                pass
        try:
            self.proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()

    def __enter__(self) -> MasiStream:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def main(argv: list[str] | None = None) -> None:  # pragma: no cover - needs ROS 2
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--model", required=True, help="masi run directory or checkpoint")
    parser.add_argument(
        "--egos",
        nargs="*",
        default=["robot"],
        help="ids to predict for (default: robot; --egos alone: every agent)",
    )
    parser.add_argument("--people", default="/people", help="people_msgs/People topic")
    parser.add_argument("--odom", default="/odom", help="nav_msgs/Odometry topic ('' = none)")
    parser.add_argument("--local", action="store_true", help="people are in the robot's frame")
    args = parser.parse_args(argv)
    if args.local and not args.odom:
        parser.error("--local needs --odom: robot-local positions are moved by the robot's pose")

    import rclpy
    from nav_msgs.msg import Odometry
    from people_msgs.msg import People
    from rclpy.node import Node
    from std_msgs.msg import String

    masi_args = ["--model", args.model] + (["--egos", *args.egos] if args.egos else [])
    stream = MasiStream(masi_args)

    class Bridge(Node):
        def __init__(self) -> None:
            super().__init__("masi_bridge")
            self.pose: tuple[float, float, float] | None = None
            self.out = self.create_publisher(String, "/masi/predictions", 10)
            self.create_subscription(People, args.people, self.on_people, 10)
            if args.odom:
                self.create_subscription(Odometry, args.odom, self.on_odom, 10)

        def on_odom(self, msg: Odometry) -> None:
            p, q = msg.pose.pose.position, msg.pose.pose.orientation
            self.pose = (p.x, p.y, yaw(q.x, q.y, q.z, q.w))

        def on_people(self, msg: People) -> None:
            if args.local and self.pose is None:  # robot-local points need the pose first
                self.get_logger().warning("masi: no odometry yet, robot-local frame skipped")
                return
            stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
            people = [(p.name, p.position.x, p.position.y) for p in msg.people]
            answer = stream.send(frame(stamp, people, self.pose, local=args.local))
            if "error" in answer:
                self.get_logger().warning(f"masi: {answer['error']}")
                return
            self.out.publish(String(data=json.dumps(answer)))
            for line in answer["summary"]:
                self.get_logger().info(line)

    rclpy.init()
    node = Bridge()
    try:
        rclpy.spin(node)
    finally:
        node.destroy_node()
        rclpy.shutdown()
        stream.close()


if __name__ == "__main__":  # pragma: no cover
    main()
