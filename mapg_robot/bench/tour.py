"""The operator's part of the `tour` closed-loop protocol: drive the simulated robot by teleop.

    op = Operator(loop, build_world(seed))
    op.tour()                       # the sim's mapping route (every room, a loop), a turn at each room
    op.place((x, y, yaw))           # drive to a query's start pose and stop there (1 cm, 1 deg)

An operator who sees the robot (the simulator's true pose, world frame) sends body Twists on the
base's command topic, as a person with a joystick would, while the mapping node maps live. Paths
come from the simulator's route planner on its ground-truth grid (sim/route.py), so the operator
never hits furniture; the pipeline under test is not involved in driving here.
"""

from __future__ import annotations

import math
import time

import numpy as np

from mapg_robot.errors import MapgError

SPEED_MPS = 0.5
LOOKAHEAD_M = 0.45
TURN_RATE = 0.8  # rad/s of the look-around turns and heading corrections
HZ = 20.0
STEP_M = 0.04  # the most the operator lets the robot drive between two looks at its pose
MARGIN_M = 0.1  # the operator's paths keep footprint + this from everything (about the robot planner's own need)
BACK_OFF_S, BACK_OFF_MPS = 0.5, 0.15  # after a bump: back the way it came for this long, at this speed


def operator_planner(world, footprint_radius: float = 0.44):
    """The operator's route planner on the world's GT grid: paths keep footprint + MARGIN_M clear, from the
    world's start. `.reaches(xy)`: whether a place can be driven to at all (a start pose in a pocket whose
    way in is narrower than that cannot: the robot's own planner could not leave it either)."""
    from mapg_robot.sim.route import GridPlanner

    return GridPlanner(world, footprint_radius + MARGIN_M, np.array(world.start_xy_yaw[:2]))


class Operator:
    """Teleop along paths with a pure-pursuit rule on the true pose (see the module docstring)."""

    def __init__(self, loop, world, footprint_radius: float = 0.44):
        self.loop, self.world = loop, world
        self.radius = footprint_radius
        self.planner = operator_planner(world, footprint_radius)
        self.driven_m = 0.0

    def _pose(self) -> tuple[float, float, float]:
        return self._status()[0]

    def _status(self) -> tuple[tuple[float, float, float], int]:
        """(true pose, collisions so far) from one simulator status."""
        st = self.loop.sim.status()
        x, y, yaw = st["pose"]
        return (float(x), float(y), float(yaw)), int(st.get("collisions", 0))

    def _back_off(self, tan: np.ndarray, bumps: int) -> int:
        """Back away along -tan (the path's direction where it ran into something) for BACK_OFF_S, or until
        it bumps into something again; returns the collisions then. A person whose robot bumped into
        furniture steps back before going on (the simulator stops motion into an obstacle, so pressing on
        along the path would hold the robot there). Not the last command reversed: on a starved loop its
        pull back onto the path outweighs the speed along it, and reversed it points at what was hit."""
        away = -BACK_OFF_MPS * np.asarray(tan, dtype=float) / (np.linalg.norm(tan) or 1e-9)
        end = time.monotonic() + BACK_OFF_S
        while time.monotonic() < end:
            (_, _, yaw), hits = self._status()
            if hits > bumps:
                break
            c, sn = math.cos(yaw), math.sin(yaw)
            self._send(c * away[0] + sn * away[1], -sn * away[0] + c * away[1], 0.0)
            time.sleep(1.0 / HZ)
        self._send(0.0, 0.0, 0.0)
        return self._status()[1]

    def _send(self, vx: float, vy: float, wz: float) -> None:
        from mapg_robot.msgs.nav import twist_msg

        self.loop.teleop_pub.publish(twist_msg(vx, vy, wz))

    def _stop(self) -> None:
        for _ in range(3):
            self._send(0.0, 0.0, 0.0)
        self.loop.wait_rest(5.0)

    def follow(self, points: np.ndarray, final_yaw: float | None = None, timeout_s: float = 240.0) -> None:
        """Drive along `points` (N, 2, densely sampled), world frame, facing the direction of travel; stop at
        the end."""
        pts = np.asarray(points, dtype=float)
        s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
        end = time.monotonic() + timeout_s
        last, i, t_last, dt = None, 0, None, 1.0 / HZ
        bumps, pace, tan = None, 1.0, None
        while time.monotonic() < end:
            now = time.monotonic()
            dt = 0.7 * dt + 0.3 * (now - t_last) if t_last is not None else dt  # this loop's real period
            t_last = now
            (x, y, yaw), hits = self._status()
            if bumps is not None and hits > bumps and tan is not None:  # it bumped into something: step back,
                bumps = self._back_off(tan, hits)  # then go on at half the pace (a starved loop steers late)
                pace, t_last = max(0.25, 0.5 * pace), None
                continue
            bumps = hits
            if last is not None:
                self.driven_m += math.hypot(x - last[0], y - last[1])
            last = (x, y)
            win = slice(i, int(np.searchsorted(s, s[i] + 1.0)) + 1)  # progress only forward (a route may cross itself)
            i += int(np.argmin(np.hypot(pts[win, 0] - x, pts[win, 1] - y)))
            goal = pts[-1]
            left = s[-1] - s[i] + math.hypot(goal[0] - x, goal[1] - y) * (i == len(pts) - 1)
            if math.hypot(goal[0] - x, goal[1] - y) < 0.03:
                break
            # along the path's tangent plus a pull onto it: a holonomic base tracks within centimetres,
            # so the round footprint keeps the route's clearance through doorways
            j = min(int(np.searchsorted(s, s[i] + LOOKAHEAD_M)), len(pts) - 1)
            k = min(int(np.searchsorted(s, s[i] + 0.1)), len(pts) - 1)
            tan = pts[k] - pts[i] if k > i else goal - np.array([x, y])
            tan = tan / (np.linalg.norm(tan) or 1e-9)
            ahead = pts[j] - pts[k] if j > k else tan
            bend = math.acos(max(-1.0, min(1.0, float(np.dot(tan, ahead / (np.linalg.norm(ahead) or 1e-9))))))
            speed = min(SPEED_MPS * max(0.3, 1.0 - bend / (0.5 * math.pi)), 0.1 + 0.8 * left)
            # a person watching a laggy video feed slows down: at most STEP_M driven between two looks (a loop
            # starved on a loaded machine steered blind for 0.2-0.5 s and pushed the robot into furniture)
            speed = pace * min(speed, STEP_M / max(dt, 1e-3))
            vw = speed * tan + 2.0 * (pts[i] - np.array([x, y]))
            c, sn = math.cos(yaw), math.sin(yaw)
            vx, vy = c * vw[0] + sn * vw[1], -sn * vw[0] + c * vw[1]
            want = math.atan2(tan[1], tan[0]) if left > 0.3 or final_yaw is None else final_yaw
            wz = max(-TURN_RATE, min(TURN_RATE, 1.5 * math.remainder(want - yaw, 2 * math.pi)))
            self._send(vx, vy, wz)
            time.sleep(1.0 / HZ)
        else:
            self._stop()
            raise MapgError(f"the operator did not reach ({pts[-1][0]:.2f}, {pts[-1][1]:.2f}) within {timeout_s:g} s "
                            f"(at {self._pose()}, {s[i]:.1f} of {s[-1]:.1f} m along the path, "
                            f"{self.loop.sim.status()['collisions']} collisions)")
        self._stop()

    def turn_to(self, yaw_goal: float, tol_rad: float = math.radians(1.0), timeout_s: float = 30.0) -> None:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            err = math.remainder(yaw_goal - self._pose()[2], 2 * math.pi)
            if abs(err) < tol_rad:
                break
            self._send(0.0, 0.0, max(-TURN_RATE, min(TURN_RATE, 1.2 * err + math.copysign(0.05, err))))
            time.sleep(1.0 / HZ)
        self._stop()

    def look_around(self) -> None:
        """One full turn in place (the mapping node sees the whole room)."""
        self.loop.drive([((0.0, 0.0, TURN_RATE), 2 * math.pi / TURN_RATE + 0.3)])

    def tour(self) -> float:
        """The simulator's mapping route with a turn in place at every room; returns metres driven."""
        from mapg_robot.sim.route import plan_route

        route = plan_route(self.world, self.radius)
        self.look_around()
        for stretch in route.stretches:
            self.follow(stretch.points)
            if stretch.dwell:
                self.look_around()
        return self.driven_m

    def place(self, pose: tuple[float, float, float], tol_m: float = 0.01) -> None:
        """Drive to `pose` (x, y, yaw, world) on a path clear of everything, then turn to its yaw."""
        from mapg_robot.sim.route import resample

        x, y, _ = self._pose()
        goal = np.array(pose[:2], dtype=float)
        pts = self.planner.path(np.array([x, y]), goal)
        pts[0], pts[-1] = (x, y), goal
        self.follow(resample(self.planner.shortcut(pts), 0.02), final_yaw=float(pose[2]))
        for _ in range(3):  # creep the last centimetres (the base's acceleration limits overshoot)
            x, y, yaw = self._pose()
            ex, ey = goal[0] - x, goal[1] - y
            if math.hypot(ex, ey) <= tol_m:
                break
            c, sn = math.cos(yaw), math.sin(yaw)
            self.loop.drive([((0.5 * (c * ex + sn * ey), 0.5 * (-sn * ex + c * ey), 0.0), 2.0)])
        self.turn_to(float(pose[2]))
