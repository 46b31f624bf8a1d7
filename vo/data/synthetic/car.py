"""The street's camera motion: a car on the road (`vo.data.synthetic.road`).

The camera rides 1.65 m high on a car whose speed changes (accelerations, braking for
turns, stops), which changes lanes, and pitches and rolls a little with the accelerations
and the road.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.spatial.transform import Rotation

from vo.data.synthetic.road import LANE_CENTRES, RoadPath, road_path
from vo.data.synthetic.scene import smooth_noise

CAMERA_HEIGHT = 1.65
"""Camera height above the road in metres (KITTI's left camera)."""


def _speed_profile(
    rng: np.random.Generator, path: RoadPath, duration: float, dt: float = 0.01
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Car speed over time: random targets and stops, braking for curves, smooth accelerations.

    Returns ``(t, s, v, a)`` sampled every ``dt`` seconds (times, arc length, m/s, m/s^2).
    """
    a_lat, a_brake = 2.5, 2.5
    vmax = np.minimum(16.0, np.sqrt(a_lat / np.maximum(np.abs(path.curvature), 1e-6)))
    ds = path.s[1] - path.s[0]
    cap = vmax.copy()
    for i in range(cap.size - 2, -1, -1):
        cap[i] = min(cap[i], np.sqrt(cap[i + 1] ** 2 + 2 * a_brake * ds))
    n = int(np.ceil(duration / dt)) + 1
    t = np.arange(n) * dt
    # Piecewise-constant speed targets, with stops.
    targets = np.empty(n)
    k = 0
    while k < n:
        if k > 0 and rng.random() < 0.12:
            span, value = rng.uniform(1.5, 4.0), 0.0
        else:
            span, value = rng.uniform(4.0, 12.0), rng.uniform(4.0, 14.0)
        m = int(span / dt)
        targets[k : k + m] = value
        k += m
    # Drivers never hold a speed exactly: the targets wander by a few percent.
    targets *= 1 + 0.08 * smooth_noise(rng, (3.0, 10.0))(t)
    gain, tau, a_up, a_down = 0.8, 0.5, rng.uniform(1.2, 2.2), 3.5
    s = np.zeros(n)
    v = np.zeros(n)
    a = np.zeros(n)
    v[0] = min(targets[0], np.interp(0.0, path.s, cap))
    for i in range(1, n):
        goal = min(targets[i], np.interp(s[i - 1], path.s, cap))
        cmd = np.clip(gain * (goal - v[i - 1]), -a_down, a_up)
        a[i] = a[i - 1] + (cmd - a[i - 1]) * dt / tau
        v[i] = max(0.0, v[i - 1] + a[i] * dt)
        if v[i] == 0.0:
            a[i] = 0.0
        s[i] = s[i - 1] + (v[i - 1] + v[i]) / 2 * dt
    return t, s, v, a


def _lane_offset(rng: np.random.Generator, s_end: float) -> Callable[[np.ndarray], np.ndarray]:
    """Lateral offset (metres, right positive) of the car as a function of arc length."""
    knots = [0.0]
    lanes = [LANE_CENTRES[rng.integers(2)]]
    pos = rng.uniform(40, 150)
    while pos < s_end + 100:
        knots += [pos, pos + rng.uniform(30, 60)]
        lanes += [lanes[-1], LANE_CENTRES[1] if lanes[-1] == LANE_CENTRES[0] else LANE_CENTRES[0]]
        pos += rng.uniform(80, 300)
    knots_a = np.asarray(knots)
    lanes_a = np.asarray(lanes)
    wander = smooth_noise(rng, (20.0, 80.0))

    def offset(s: np.ndarray) -> np.ndarray:
        s = np.asarray(s, dtype=np.float64)
        i = np.clip(np.searchsorted(knots_a, s) - 1, 0, len(knots_a) - 1)
        j = np.minimum(i + 1, len(knots_a) - 1)
        span = np.maximum(knots_a[j] - knots_a[i], 1e-9)
        w = np.clip((s - knots_a[i]) / span, 0, 1)
        w = np.where(j > i, (1 - np.cos(np.pi * w)) / 2, 0.0)
        return lanes_a[i] * (1 - w) + lanes_a[j] * w + 0.12 * wander(s)

    return offset


def drive(
    rng: np.random.Generator, duration: float
) -> tuple[Callable[[np.ndarray], np.ndarray], RoadPath, float]:
    """A road and a car's camera motion on it: ``(motion, path, final arc length)``."""
    path = road_path(rng, length=16.0 * duration + 320.0)
    t_grid, s_grid, v_grid, a_grid = _speed_profile(rng, path, duration)
    s_end = float(s_grid[-1])
    offset = _lane_offset(rng, s_end)
    pitch_noise = smooth_noise(rng, (8.0, 40.0))
    roll_noise = smooth_noise(rng, (8.0, 40.0))
    bounce = smooth_noise(rng, (3.0, 15.0))

    def motion(t: np.ndarray) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t, dtype=np.float64))
        s = np.interp(t, t_grid, s_grid)
        speed = np.interp(t, t_grid, v_grid)
        acc = np.interp(t, t_grid, a_grid)
        lat = offset(s)
        centre, _, normal = path.at(s)
        eps = 0.25
        slope = (offset(s + eps) - offset(s - eps)) / (2 * eps)
        # Heading of the road plus the angle of the lane changes; the body pitches with
        # the acceleration and rolls with the lateral acceleration, plus road noise.
        yaw = np.interp(s, path.s, path.heading) + np.arctan(slope)
        kappa = np.interp(s, path.s, path.curvature)
        pitch = 0.004 * acc + 0.003 * pitch_noise(s)
        roll = -0.004 * speed**2 * kappa + 0.002 * roll_noise(s)
        xz = centre + lat[:, None] * normal
        poses = np.tile(np.eye(4), (t.size, 1, 1))
        poses[:, :3, :3] = Rotation.from_euler(
            "YXZ", np.stack([yaw, pitch, roll], axis=1)
        ).as_matrix()
        poses[:, 0, 3] = xz[:, 0]
        poses[:, 1, 3] = -CAMERA_HEIGHT + 0.01 * bounce(s)
        poses[:, 2, 3] = xz[:, 1]
        return poses

    return motion, path, s_end


def street_motion(rng: np.random.Generator, duration: float) -> Callable[[np.ndarray], np.ndarray]:
    """The car's camera motion alone (what `street_scene` with the same ``rng`` drives).

    Returns:
        A function of times ``(N,)`` in seconds to camera-to-world poses ``(N, 4, 4)``.
    """
    return drive(rng, duration)[0]
