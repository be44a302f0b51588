"""A ruckig trajectory evaluated at many times at once: `Trajectory.at_time`'s numbers, bit for bit, in numpy.

`states_at(traj, times)` equals `np.array([traj.at_time(t) for t in times])` ((M, 3, DoFs): position,
velocity, acceleration per DoF) and `positions_at(traj, times, dofs)` its positions of some DoFs,
without a Python call into ruckig per time: the trajectory's own profile data (the brake
pre-trajectory's two phases, the seven constant-jerk phases, the final state) is read once and
every time is integrated in one vectorised pass with at_time's branches (brake phase by
`t < brake.t[0]`, profile phase by `std::upper_bound` on the phase end times, constant
acceleration after a DoF's profile or the trajectory's end), its time differences (the same
subtractions in the same order) and ruckig's `integrate` expression (p0 + t (v0 + t (a0 / 2 +
t j / 6)), v0 + t (a0 + t j / 2), a0 + t j), so the results are the same doubles
(tests/test_motion_ruckig_eval.py checks that against `at_time` on random trajectories, brake
phases and boundary times included). A trajectory with intermediate sections (which the
community edition never computes), and fewer than `LOOP_BELOW` times (one at_time call per
time is then faster than the vectorised pass's fixed cost), go through `at_time`.
"""

from __future__ import annotations

from itertools import accumulate

import numpy as np

# rows of a DoF's phase table: 0-6 the profile's phases, 7 after its end, 8-9 the brake phases, 10 the trajectory's end
_TAIL, _BRAKE, _END = 7, 8, 10
#: fewer times than this go through at_time (the same numbers): the vectorised pass costs ~0.1 ms per trajectory
LOOP_BELOW = 64


def states_at(traj, times: np.ndarray) -> np.ndarray:
    """(M, 3, DoFs) position, velocity and acceleration of a ruckig `Trajectory` at each of `times` (M,) s."""
    t = np.asarray(times, dtype=np.float64).reshape(-1)
    sections = traj.profiles
    if len(sections) != 1 or len(t) < LOOP_BELOW:
        return np.array([traj.at_time(float(ti)) for ti in t]).reshape(len(t), 3, len(sections[0]))
    ended = t >= traj.duration
    profiles = sections[0]
    out = np.empty((len(t), 3, len(profiles)))
    for dof, prof in enumerate(profiles):
        tau, row = _phase(prof, t, ended)
        p0, v0, a0, j = row.T
        out[:, 0, dof] = p0 + tau * (v0 + tau * (a0 / 2 + tau * j / 6))
        out[:, 1, dof] = v0 + tau * (a0 + tau * j / 2)
        out[:, 2, dof] = a0 + tau * j
    return out


def positions_at(traj, times: np.ndarray, dofs: tuple[int, ...]) -> np.ndarray:
    """(M, len(dofs)) positions of the DoFs `dofs` at `times` (M,) s: `states_at(traj, times)[:, 0, dofs]`."""
    t = np.asarray(times, dtype=np.float64).reshape(-1)
    sections = traj.profiles
    if len(sections) != 1 or len(t) < LOOP_BELOW:
        return np.array([traj.at_time(float(ti))[0] for ti in t]).reshape(len(t), len(sections[0]))[:, list(dofs)]
    ended = t >= traj.duration
    profiles = sections[0]
    out = np.empty((len(t), len(dofs)))
    for col, dof in enumerate(dofs):
        tau, row = _phase(profiles[dof], t, ended)
        p0, v0, a0, j = row.T
        out[:, col] = p0 + tau * (v0 + tau * (a0 / 2 + tau * j / 6))
    return out


def _phase(prof, t: np.ndarray, ended: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(tau (M,) time into its phase, (M, 4) the phase's start p, v, a and jerk) of one DoF at times t."""
    t_sum = np.array(list(accumulate(prof.t)))  # ruckig's t_sum[i+1] = t_sum[i] + t[i+1]
    brake = prof.brake
    t_brake = float(brake.duration)
    p, v, a, j = prof.p, prof.v, prof.a, prof.j
    end = (p[7], v[7], a[7], 0.0)
    table = np.array([*zip(p[:7], v[:7], a[:7], j), end, end, end, end])  # (11, 4); rows 8, 9 for a brake
    off = np.zeros(11)  # subtracted from the phase's clock (see below)
    off[1:8] = t_sum
    local = t - t_brake if t_brake > 0 else t  # the profile's clock
    ph = np.searchsorted(t_sum, local, side="right")  # std::upper_bound; 7 = past the profile's end
    clock = local
    if t_brake > 0:
        b_t0 = float(brake.t[0])
        table[_BRAKE:_BRAKE + 2] = list(zip(brake.p, brake.v, brake.a, brake.j))
        off[_BRAKE + 1] = b_t0
        in_brake = t < t_brake
        ph = np.where(in_brake, np.where(t < b_t0, _BRAKE, _BRAKE + 1), ph)
        clock = np.where(in_brake, t, local)
    if ended.any():  # at or after the trajectory's end: clock t - (brake + profile duration)
        off[_END] = t_brake + t_sum[6]
        ph = np.where(ended, _END, ph)
        clock = np.where(ended, t, clock)
    return clock - off[ph], table[ph]
