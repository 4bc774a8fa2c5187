"""The MPC's rewritten hot paths against the code they replace: identical results, bit for bit.

``separation``'s closed forms, ``human_reference``, ``rollout``, the greedy planner, the
yield layer's check and the SQP's checks (``violation``'s one separation call, the merit's
row violation and stage costs) were rewritten for fewer numpy calls (fused x/y products,
both sector edges at once, work shared by the bisection's checks, scalar clips as numpy
computes them).
The replaced code is kept below (``plain_*``, the greedy's in :class:`PlainGreedy`) and every
test compares the two with exact equality (``tobytes``) on random inputs and on the inputs a
closed loop of the MPC and the greedy planner in the field produces. Their docstrings are in
the modules; here each says only that it is the replaced code.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from hristudy.core.types import (
    Action,
    Ball,
    Estimate,
    Participant,
    Polygon,
    Prediction,
    Sector,
    World,
)
from hristudy.plugins.mpc import GreedyPlanner, MPCPlanner, greedy, sqp
from hristudy.plugins.mpc.geometry import (
    TWO_PI,
    Shapes,
    _Prepared,
    _search,
    _sector_support,
    separation,
)
from hristudy.plugins.mpc.greedy import _N_ACCEL_CANDIDATES, _N_HEADINGS, _N_TURN_CANDIDATES
from hristudy.plugins.mpc.scene import Limits, human_reference, label_indices, rollout
from hristudy.plugins.mpc.yielding import (
    Hazard,
    YieldCheck,
    check_control,
    filter_control,
)

# ---------------------------------------------------------------- the replaced code


def plain_proj(p, s0, s1):
    """The replaced code."""
    d = s1 - s0
    dx, dy = d[..., 0], d[..., 1]
    e = p - s0
    den = np.maximum(dx * dx + dy * dy, 1e-300)
    t = (e[..., 0] * dx + e[..., 1] * dy) / den
    np.clip(t, 0.0, 1.0, out=t)
    return s0 + t[..., None] * d


def plain_ball_form(center: np.ndarray, radius: np.ndarray, a: np.ndarray, b: np.ndarray):
    """The replaced code."""
    c = center[:, None, :]
    q = plain_proj(c, a[None], b[None])
    rel = q - c
    d = np.sqrt(rel[..., 0] ** 2 + rel[..., 1] ** 2)
    ok = d > 1e-9
    normal = rel / np.where(ok, d, 1.0)[..., None]
    normal[~ok] = (1.0, 0.0)
    offset = np.einsum("kmi,ki->km", normal, center) + radius[:, None]
    gap = np.minimum(np.einsum("kmi,mi->km", normal, a), np.einsum("kmi,mi->km", normal, b))
    return normal, offset, gap - offset, ok


def plain_closed_form(prep: _Prepared, a: np.ndarray, b: np.ndarray):
    """The replaced code."""
    ks, m = len(prep.sector), len(a)
    c, r = prep.c, prep.r
    A, B = a[None], b[None]  # (1, m, 2)
    # the segment's points closest to the sector's vertices (centre, edge ends): (3, ks, m, 2)
    d_ab = B - A
    dx, dy = d_ab[..., 0], d_ab[..., 1]
    den = np.maximum(dx * dx + dy * dy, 1e-300)
    e = prep.verts - A
    t = (e[..., 0] * dx + e[..., 1] * dy) / den
    np.clip(t, 0.0, 1.0, out=t)
    SV = A + t[..., None] * d_ab
    # candidates on the sector for the points A, B and SV[0] (arc or edge 1; edge 1; edge 2)
    P = np.empty((3, ks, m, 2))
    P[0], P[1], P[2] = A, B, SV[0]
    v = P - c
    vx, vy = v[..., 0], v[..., 1]
    dist = np.hypot(vx, vy)
    arc = c + r * v / np.maximum(dist, 1e-300)[..., None]
    in_arc = np.mod(np.arctan2(vy, vx) - prep.start, TWO_PI) <= prep.span
    Q = np.empty((3, 3, ks, m, 2))  # (candidate kind, point, ...)
    t1 = (vx * prep.d1[..., 0] + vy * prep.d1[..., 1]) / prep.den1
    np.clip(t1, 0.0, 1.0, out=t1)
    np.add(c, t1[..., None] * prep.d1, out=Q[1])
    t2 = (vx * prep.d2[..., 0] + vy * prep.d2[..., 1]) / prep.den2
    np.clip(t2, 0.0, 1.0, out=t2)
    np.add(c, t2[..., None] * prep.d2, out=Q[2])
    Q[0] = Q[1]
    np.copyto(Q[0], arc, where=in_arc[..., None])
    # differences of the ten pairs, in the order the argmin breaks ties by
    D = np.empty((10, ks, m, 2))
    np.subtract(A, Q[:, 0], out=D[0:3])
    np.subtract(B, Q[:, 1], out=D[3:6])
    np.subtract(SV, prep.verts, out=D[6:9])
    np.subtract(SV[0], Q[0, 2], out=D[9])
    d = np.hypot(D[..., 0], D[..., 1])
    best = np.argmin(d, axis=0).ravel()
    pair = np.arange(ks * m)
    db = d.reshape(10, -1)[best, pair].reshape(ks, m)
    normal = D.reshape(10, -1, 2)[best, pair].reshape(ks, m, 2)
    normal /= np.maximum(db, 1e-300)[..., None]
    nx, ny = normal[..., 0], normal[..., 1]
    offset = _sector_support(*prep.support_args, np.arctan2(ny, nx))
    gap = np.minimum(nx * a[:, 0] + ny * a[:, 1], nx * b[:, 0] + ny * b[:, 1]) - offset
    # certified: disjoint, convex, and the half-plane's gap equals the candidate distance
    ok = (db > 1e-9) & prep.convex & (np.abs(gap - db) <= 1e-7 * (1.0 + db))
    return normal, offset, gap, ok


def plain_separation(
    shapes: Shapes, a: np.ndarray, b: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The replaced code."""
    a = np.asarray(a, float)
    b = a if b is None else np.asarray(b, float)
    k, m = shapes.count, len(a)
    if k == 0 or m == 0:
        return np.zeros((k, m, 2)), np.zeros((k, m)), np.full((k, m), np.inf)
    prep = shapes._prep
    if prep.ks == 0:
        return _search(shapes, a, b)
    if len(prep.sector) == k:  # sectors only: no assembly
        normal, offset, gap, ok = plain_closed_form(prep, a, b)
    elif len(prep.ball) == k:
        normal, offset, gap, ok = plain_ball_form(prep.ball_center, prep.ball_radius, a, b)
    else:
        normal = np.zeros((k, m, 2))
        offset = np.zeros((k, m))
        gap = np.zeros((k, m))
        ok = np.zeros((k, m), bool)
        if len(prep.ball):
            j = prep.ball
            normal[j], offset[j], gap[j], ok[j] = plain_ball_form(
                prep.ball_center, prep.ball_radius, a, b
            )
        if len(prep.sector):
            j = prep.sector
            normal[j], offset[j], gap[j], ok[j] = plain_closed_form(prep, a, b)
    if not ok.all():
        j = np.flatnonzero(~ok.all(axis=1))  # obstacles with a pair left to search
        n2, o2, g2 = _search(shapes.take(j), a, b)
        bad = ~ok[j]
        for arr, new in ((normal, n2), (offset, o2), (gap, g2)):
            sub = arr[j]
            sub[bad] = new[bad]
            arr[j] = sub
    return normal, offset, gap


def plain_estimate_state(estimate: Estimate | None) -> tuple[np.ndarray, np.ndarray] | None:
    if estimate is None:
        return None
    m = np.asarray(estimate.mean, float)
    try:
        return m[label_indices(estimate, "x", "y")], m[label_indices(estimate, "vx", "vy")]
    except ValueError:
        return m[[0, 2]], m[[1, 3]]


def plain_human_reference(
    t: float,
    prediction: Prediction,
    estimate: Estimate | None,
    horizon: int,
    dt: float,
    speed_from: str = "prediction",
) -> tuple[np.ndarray, np.ndarray]:
    """The replaced code."""
    mean = np.asarray(prediction.mean, float)[:, :2]
    times = prediction.t + prediction.dt * np.arange(1, len(mean) + 1)
    est = plain_estimate_state(estimate)
    if est is not None and estimate.t < times[0] - 1e-9:
        times = np.concatenate([[estimate.t], times])
        mean = np.vstack([est[0], mean])
    query = t + dt * np.arange(horizon + 1)
    if len(times) == 1:
        vel = est[1] if est is not None else np.zeros(2)
        pos = mean[0] + (query - times[0])[:, None] * vel
    else:
        pos = np.column_stack([np.interp(query, times, mean[:, j]) for j in range(2)])
        v_first = (mean[1] - mean[0]) / (times[1] - times[0])
        v_last = (mean[-1] - mean[-2]) / (times[-1] - times[-2])
        before, after = query < times[0], query > times[-1]
        pos[before] = mean[0] + (query[before] - times[0])[:, None] * v_first
        pos[after] = mean[-1] + (query[after] - times[-1])[:, None] * v_last
    if speed_from == "estimate" and est is not None:
        speeds = np.full(horizon + 1, float(np.hypot(*est[1])))
    else:
        steps = np.linalg.norm(np.diff(pos, axis=0), axis=1) / dt
        speeds = np.concatenate([steps[:1], steps]) if len(steps) else np.zeros(1)
    return pos, speeds


def plain_rollout(state: np.ndarray, controls: np.ndarray, dt: float) -> np.ndarray:
    """The replaced code."""
    n = len(controls)
    x, y, th, v = (float(c) for c in state[:4])
    rows = [(x, y, th, v)]
    for a, w in np.asarray(controls, float).tolist():  # scalar loop: cheap at N <= 50
        x, y = x + v * math.cos(th) * dt, y + v * math.sin(th) * dt
        th, v = th + w * dt, v + a * dt
        rows.append((x, y, th, v))
    return np.array(rows).reshape(n + 1, 4)


def plain_segment_distance(q: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """The replaced code."""
    ab = b - a
    den = float(ab @ ab)
    lam = 0.0 if den <= 1e-18 else min(max(float((q - a) @ ab) / den, 0.0), 1.0)
    return float(np.linalg.norm(q - (a + lam * ab)))


def plain_check_control(
    robot: np.ndarray, u: np.ndarray, hazard: Hazard, limits: Limits, dt: float
) -> YieldCheck:
    """The replaced code."""
    x, y, th, v = (float(c) for c in robot[:4])
    a, w = float(u[0]), float(u[1])
    p0 = np.array([x, y])
    p1 = p0 + v * dt * np.array([math.cos(th), math.sin(th)])  # eq. (5a)
    th1, v1 = th + w * dt, max(v + a * dt, 0.0)
    brake = -float(limits.accel[0])
    if brake <= 0.0:
        raise ValueError("the yield layer needs a braking deceleration (accel lower bound < 0)")
    stop = p1 + v1 * v1 / (2.0 * brake) * np.array([math.cos(th1), math.sin(th1)])
    t_stop = v1 / brake
    human = hazard.pos
    clearance = min(plain_segment_distance(human, p0, p1), plain_segment_distance(human, p1, stop))
    rel = human - p0
    dist = float(np.linalg.norm(rel))
    n = rel / dist if dist > 1e-9 else np.array([1.0, 0.0])  # robot -> human
    sigma_n = math.sqrt(max(float(n @ hazard.cov @ n), 0.0))
    approach = max(0.0, -float(n @ hazard.vel))
    required = approach * (dt + t_stop) + hazard.contact + hazard.z * sigma_n
    check = YieldCheck(clearance=clearance, required=required)
    if hazard.goals is None or not len(hazard.goals):
        return check
    # a known stopping place near the estimate: the human may stand there already (the
    # estimate overshoots a stop by about speed x detection lag) and walk off from it in
    # any direction, also back towards the robot, at its speed
    speed = float(np.linalg.norm(hazard.vel))
    reach = speed * hazard.stop_lag + hazard.z * sigma_n
    worst = check.clearance - check.required
    for g in np.asarray(hazard.goals, float).reshape(-1, 2):
        if float(np.linalg.norm(g - human)) > reach:
            continue
        c_g = min(plain_segment_distance(g, p0, p1), plain_segment_distance(g, p1, stop))
        r_g = speed * (dt + t_stop) + hazard.contact
        if c_g - r_g < worst:
            worst, check = c_g - r_g, YieldCheck(clearance=c_g, required=r_g)
    return check


class PlainGreedy(GreedyPlanner):
    """The greedy planner's replaced plan and guard."""

    def plan(
        self,
        t: float,
        robot: np.ndarray,
        prediction: Prediction | None,
        estimate: Estimate | None,
    ) -> Action:
        """The replaced code."""
        p, lim = self.params, self._limits
        dt = p.dt
        x, y, th, v = (float(c) for c in robot[:4])
        p1 = np.array([x + v * np.cos(th) * dt, y + v * np.sin(th) * dt])
        if prediction is None or prediction.mean is None or len(prediction.mean) == 0:
            return Action(u=np.array([max(lim.accel[0], -v / dt), 0.0]), info={"guard": 1.0})
        human, speeds = plain_human_reference(
            t, prediction, estimate, 1, dt, speed_from=p.human_speed
        )
        h1, v_h = human[1], float(speeds[1])

        to_h = h1 - p1
        d = float(np.linalg.norm(to_h))
        d_s = max(p.safety_distance, lim.robot_radius + lim.human_radius)
        d_c = max(p.comfort_distance, d_s)
        if d <= d_s:
            v_des = 0.0
        elif d < d_c:
            v_des = v_h * (d - d_s) / (d_c - d_s)
        else:
            v_des = v_h + p.catchup_gain * (d - d_c)
        a = float(np.clip((v_des - v) / dt, *lim.accel))
        a = max(a, -v / dt)
        heading = np.arctan2(to_h[1], to_h[0]) if d > 1e-9 else th
        err = (heading - th + np.pi) % (2 * np.pi) - np.pi
        w = float(np.clip(err / dt, *lim.turn_rate))

        guard = 0.0
        if p.avoid_obstacles and self._shapes.count:
            a, w, guard = self._guard(p1, th, v, a, w, max(p.obstacle_margin, lim.robot_radius))
        return Action(u=np.array([a, w]), info={"guard": guard, "distance": d})

    def _guard(self, p1, th, v, a, w, margin) -> tuple[float, float, float]:
        """The replaced code."""
        lim, dt = self._limits, self.params.dt
        # the look-ahead of the last resort, also the longest segment any candidate below takes
        look = max((v + a * dt) * dt, 0.5 * margin, 0.1)
        shapes = self._near(p1, look, margin)
        if shapes is None:  # every segment is provably clear of every obstacle
            return a, w, 0.0
        cands = np.linspace(*lim.turn_rate, _N_TURN_CANDIDATES)
        cands = np.concatenate([[w], cands[np.argsort(np.abs(cands - w), kind="stable")]])
        _, _, g1 = plain_separation(shapes, p1[None])
        need = np.minimum(margin, g1[:, 0]) - 1e-9  # per obstacle: margin, or no closer

        def clearance_ok(acc: float, shapes=shapes, need=need) -> tuple[np.ndarray, np.ndarray]:
            v1 = max(v + acc * dt, 0.0)
            heads = th + cands * dt
            p2 = p1 + v1 * dt * np.column_stack([np.cos(heads), np.sin(heads)])
            _, _, gap = plain_separation(shapes, np.repeat(p1[None], len(cands), 0), p2)
            return np.all(gap >= need[:, None], axis=0), np.min(gap - need[:, None], axis=0)

        ok, _ = clearance_ok(a)
        idx = np.flatnonzero(ok)
        if len(idx) and idx[0] == 0:
            return a, w, 0.0
        if len(idx):
            return a, float(cands[idx[0]]), 1.0
        # none at the desired acceleration: slow down only as much as needed (a shorter
        # segment turns more sharply)
        brake = max(lim.accel[0], -v / dt)
        for acc in np.linspace(a, brake, _N_ACCEL_CANDIDATES)[1:]:
            if v + acc * dt <= 1e-6:
                break  # standing still is "admissible" but gets nowhere: turn (below)
            idx = np.flatnonzero(clearance_ok(acc)[0])
            if len(idx):
                return float(acc), float(cands[idx[0]]), 1.0
        # no admissible turn this step: brake and turn (on the spot once stopped) towards the
        # admissible heading nearest the desired one, judged on a look-ahead segment
        heads = th + w * dt + np.linspace(-np.pi, np.pi, _N_HEADINGS, endpoint=False)
        p2 = p1 + look * np.column_stack([np.cos(heads), np.sin(heads)])
        _, _, gap = plain_separation(shapes, np.repeat(p1[None], len(heads), 0), p2)
        free = np.all(gap >= need[:, None], axis=0)
        if not free.any():
            # the least-bad turn rate by its slack against every obstacle, far ones included
            _, _, g1 = plain_separation(self._shapes, p1[None])
            need = np.minimum(margin, g1[:, 0]) - 1e-9
            _, slack = clearance_ok(brake, self._shapes, need)
            return brake, float(cands[int(np.argmax(slack))]), 1.0
        off = heads[free] - th  # turn needed to face each admissible heading
        off = (off + np.pi) % (2 * np.pi) - np.pi
        desired = (w * dt + np.pi) % (2 * np.pi) - np.pi
        err = (off - desired + np.pi) % (2 * np.pi) - np.pi
        target = off[int(np.argmin(np.abs(err)))]
        return brake, float(np.clip(target / dt, *lim.turn_rate)), 1.0


# ---------------------------------------------------------------- comparisons
def same(x, y) -> bool:
    """Exact equality: dtype, shape and bytes of arrays, recursively."""
    if isinstance(x, Action):
        return same(x.u, y.u) and same(x.info, y.info)
    if isinstance(x, YieldCheck):
        return same(x.clearance, y.clearance) and same(x.required, y.required)
    if isinstance(x, (tuple, list)):
        return len(x) == len(y) and all(same(p, q) for p, q in zip(x, y, strict=True))
    if isinstance(x, dict):
        return x.keys() == y.keys() and all(same(x[k], y[k]) for k in x)
    if isinstance(x, (np.ndarray, np.generic)) or isinstance(y, (np.ndarray, np.generic)):
        x, y = np.asarray(x), np.asarray(y)
        return x.dtype == y.dtype and x.shape == y.shape and x.tobytes() == y.tobytes()
    if isinstance(x, float):
        return isinstance(y, float) and np.float64(x).tobytes() == np.float64(y).tobytes()
    return type(x) is type(y) and x == y


SEMI = Sector(np.array([100.0, 33.0]), 20.0, np.pi / 2, 3 * np.pi / 2)  # REFERENCE A field
TOP = Sector(np.array([65.0, 100.0]), 20.0, np.pi, 2 * np.pi)
DISC = Ball(np.array([73.3, 13.3]), 3.33)
WIDE = Sector(np.array([40.0, 40.0]), 6.0, 0.0, 1.5 * np.pi)  # non-convex: searched
BOX = Polygon(np.array([[20.0, 60.0], [26.0, 60.0], [26.0, 66.0], [20.0, 66.0]]))
ORIGIN = Sector(np.array([0.0, 0.0]), 3.0, -0.5, 1.0)  # on the axes: zero coordinates


def _obstacle_sets(rng):
    sets = [(SEMI,), (DISC,), (TOP,), (SEMI, DISC), (DISC, SEMI, TOP), (SEMI, DISC, WIDE, BOX),
            (ORIGIN, DISC)]  # fmt: skip
    for _ in range(6):
        obs = []
        for _ in range(rng.integers(1, 4)):
            c = rng.uniform(-5.0, 5.0, 2)
            if rng.random() < 0.3:
                obs.append(Ball(c, rng.uniform(0.5, 3.0)))
            else:
                st = rng.uniform(-np.pi, np.pi)
                obs.append(Sector(c, rng.uniform(0.5, 3.0), st, st + rng.uniform(0.2, 2 * np.pi)))
        sets.append(tuple(obs))
    return sets


@pytest.mark.parametrize("seed", range(4))
def test_separation_equals_the_replaced_closed_forms(seed):
    rng = np.random.default_rng(seed)
    for obstacles in _obstacle_sets(rng):
        shapes = Shapes.from_obstacles(obstacles)
        centre = np.mean([getattr(o, "center", np.zeros(2)) for o in obstacles], axis=0)
        for m in (1, 2, 9, 14):
            a = centre + rng.normal(scale=rng.choice([1.0, 5.0, 30.0]), size=(m, 2))
            b = a + rng.normal(scale=rng.choice([0.1, 2.0, 10.0]), size=(m, 2))
            b[: m // 3] = a[: m // 3]  # some zero-length segments
            if seed == 0:
                a[0, 0] = 0.0  # a zero coordinate: the general path for points
            for args in ((a, b), (a,), (a, a.copy()), (np.round(a), None)):
                assert same(separation(shapes, *args), plain_separation(shapes, *args))


def test_separation_and_rollout_equal_the_replaced_code_in_closed_loop(monkeypatch):
    # every separation and rollout call of an MPC and a greedy walk in the field
    from hristudy.plugins.field import FieldSimulator

    calls = {"separation": 0, "rollout": 0}

    def checked_separation(shapes, a, b=None):
        out = separation(shapes, a, b)
        assert same(out, plain_separation(shapes, a, b))
        calls["separation"] += 1
        return out

    clipped_rollout = sqp.UnicycleSQP._clipped_rollout

    def checked_rollout(self, state, rows):
        # the SQP's own roll-out (one loop with the clipping) against the replaced rollout
        # of the clipped controls, and the new rollout against the replaced one
        U, X, Ul, Xl = clipped_rollout(self, state, rows)
        assert same(X, plain_rollout(state, U, self.s.dt))
        assert same(rollout(state, U, self.s.dt), plain_rollout(state, U, self.s.dt))
        calls["rollout"] += 1
        return U, X, Ul, Xl

    for mod in (sqp, greedy):
        monkeypatch.setattr(mod, "separation", checked_separation)
    monkeypatch.setattr(sqp.UnicycleSQP, "_clipped_rollout", checked_rollout)
    for planner in (MPCPlanner(objective="2014"), GreedyPlanner()):
        sim = FieldSimulator()
        world = sim.reset(
            rng=np.random.default_rng(0),
            sensor_rng=np.random.default_rng(1),
            participant=Participant(0),
        )
        planner.reset(rng=np.random.default_rng(2), participant=Participant(0), world=world)
        before = sim.truth().human[:2].copy()
        for k in range(300):
            truth = sim.truth()
            h = truth.human[:2].copy()
            mean = h + np.outer(np.arange(1, 6), h - before)  # constant velocity
            before = h
            act = planner.plan(0.5 * k, truth.robot, Prediction(0.5 * k, 0.5, mean=mean), None)
            for _ in range(10):
                sim.step(act)
    assert calls["separation"] > 100 and calls["rollout"] > 100


def _predictions(rng):
    """Predictions and estimates with the estimate before, at and after the prediction's start,
    MPC stages before, inside and beyond the prediction, labels default, None and reordered."""
    for _ in range(200):
        n = int(rng.integers(1, 7))
        t_pred = float(rng.uniform(0.0, 50.0))
        dt_pred = float(rng.choice([0.05, 0.25, 0.5]))
        mean = rng.normal(scale=20.0, size=(n, 2)).cumsum(axis=0)
        pred = Prediction(t_pred, dt_pred, mean=mean)
        kind = rng.integers(4)
        est = None
        if kind:
            x, vx, y, vy = rng.normal(size=4) * [20.0, 1.5, 20.0, 1.5]
            t_est = t_pred + float(rng.choice([-0.5, 0.0, dt_pred, -1e-12]))
            if kind == 1:
                est = Estimate(t_est, np.array([x, vx, y, vy]), np.eye(4))
            elif kind == 2:
                est = Estimate(t_est, np.array([x, vx, y, vy]), np.eye(4), labels=None)
            else:
                est = Estimate(
                    t_est, np.array([x, y, vx, vy, 0.1]), np.eye(5),
                    labels=("x", "y", "vx", "vy", "w"),
                )  # fmt: skip
        t = t_pred + float(rng.choice([-1.0, 0.0, 0.0, 0.3, 5.0]))
        yield t, pred, est, int(rng.integers(0, 7)), float(rng.choice([0.1, 0.5]))


def test_human_reference_equals_the_replaced_code():
    rng = np.random.default_rng(0)
    for t, pred, est, horizon, dt in _predictions(rng):
        for speed_from in ("prediction", "estimate"):
            args = (t, pred, est, horizon, dt, speed_from)
            assert same(human_reference(*args), plain_human_reference(*args))


def test_rollout_equals_the_replaced_code():
    rng = np.random.default_rng(0)
    for n in (0, 1, 5, 20):
        for _ in range(50):
            state = rng.normal(size=4) * [50.0, 50.0, 3.0, 1.5]
            controls = rng.normal(size=(n, 2)) * [1.5, 0.5]
            for s in (state, state.tolist(), np.append(state, 7.0)):
                assert same(rollout(s, controls, 0.5), plain_rollout(s, controls, 0.5))


def test_greedy_scalar_clip_is_numpys():
    vals = [-0.0, 0.0, -3.0, 1.0, -1.0, 0.5, np.nan, np.inf, -np.inf, 1e-300, -1e-300, 2.0]
    for x in vals:
        for lo, hi in ((-3.0, 1.0), (0.0, 1.0), (-0.0, 0.0), (-0.5, 0.5), (1.0, 1.0), (-1.0, -0.0),
                       (np.nan, 1.0), (0.0, np.nan)):  # fmt: skip
            assert same(greedy._clip(float(x), lo, hi), float(np.clip(x, lo, hi)))


@pytest.mark.parametrize("seed", range(3))
def test_greedy_plans_equal_the_replaced_code(seed):
    rng = np.random.default_rng(seed)
    obstacles = (SEMI, DISC, WIDE, BOX, TOP)
    w = World("unicycle", 0.05, np.array([[0.0, 100.0], [0.0, 100.0]]), (), obstacles, {})
    new, old = GreedyPlanner(), PlainGreedy()
    for p in (new, old):
        p.reset(rng=np.random.default_rng(0), participant=Participant(0), world=w)
    for _ in range(300):
        ob = obstacles[rng.integers(len(obstacles))]
        c = ob.vertices.mean(axis=0) if isinstance(ob, Polygon) else ob.center
        r = 4.0 if isinstance(ob, Polygon) else ob.radius
        ang = rng.uniform(0, 2 * np.pi)
        pos = c + (r + rng.uniform(-1.0, 8.0)) * np.array([np.cos(ang), np.sin(ang)])
        robot = np.array([*pos, rng.uniform(-np.pi, np.pi), rng.uniform(0.0, 2.0)])
        h = pos + rng.normal(scale=4.0, size=2)
        mean = h + np.outer(np.arange(1, 6) * 0.5, rng.normal(scale=1.0, size=2))
        pred = Prediction(0.0, 0.5, mean=mean)
        est = Estimate(0.0, np.array([h[0], 0.3, h[1], -0.2]), np.eye(4))
        for e in (est, None):
            assert same(new.plan(0.0, robot, pred, e), old.plan(0.0, robot, pred, e))
        args = (robot[:2], robot[2], robot[3], rng.uniform(-3.0, 1.0), rng.uniform(-0.5, 0.5), 2.0)
        assert same(new._guard(*args), old._guard(*args))


@pytest.mark.parametrize("seed", range(3))
def test_yield_check_and_filter_equal_the_replaced_code(seed, monkeypatch):
    # filter_control's bisection is unchanged, only the check it calls was rewritten: the
    # filter with the replaced check in its place must give the same control
    from hristudy.plugins.mpc import yielding

    rng = np.random.default_rng(seed)
    lim = Limits((-3.0, 1.0), (-0.5, 0.5), 0.5, 0.3)
    for _ in range(200):
        robot = np.array([*rng.normal(scale=3.0, size=2), rng.uniform(-np.pi, np.pi),
                          rng.uniform(0.0, 2.0)])  # fmt: skip
        cov = np.diag(rng.uniform(0.01, 2.0, 2))
        goals = rng.normal(scale=3.0, size=(3, 2)) if rng.random() < 0.5 else None
        hazard = Hazard(
            rng.normal(scale=3.0, size=2), rng.normal(size=2), cov, 1.0,
            float(rng.choice([0.05, 0.2])), goals, float(rng.choice([0.0, 1.0])),
        )  # fmt: skip
        u = np.array([rng.uniform(-3.0, 1.0), rng.uniform(-0.5, 0.5)])
        assert same(check_control(robot, u, hazard, lim, 0.5),
                    plain_check_control(robot, u, hazard, lim, 0.5))  # fmt: skip
        got = filter_control(robot, u, hazard, lim, 0.5)

        def replaced(_swept, a, robot=robot, u=u, hazard=hazard):
            return plain_check_control(robot, np.array([a, u[1]]), hazard, lim, 0.5)

        with monkeypatch.context() as m:
            m.setattr(yielding._Swept, "check", replaced)
            want = filter_control(robot, u, hazard, lim, 0.5)
        assert same(got, want)


# ---------------------------------------------------------------- the SQP's checks


def plain_violation(sqp_: sqp.UnicycleSQP, prob, n: int, X: np.ndarray) -> float:
    """The replaced code (three separation calls)."""
    s = sqp_.s
    worst = 0.0
    if n >= 2:
        d = np.linalg.norm(X[2 : n + 1, :2] - prob.human[2 : n + 1], axis=1)
        need = prob.safety_rows(s.safety_row)[2 : n + 1]
        worst = max(worst, float(np.max(need - d)))
        if s.comfort == "hard":
            worst = max(worst, float(np.max(s.comfort_band[0] - d)))
            worst = max(worst, float(np.max(d - s.comfort_band[1])))
        if sqp_.shapes.count:
            pts = X[2 : n + 1, :2]
            _, _, gp = separation(sqp_.shapes, pts)
            worst = max(worst, float(np.max(s.margin - gp)))
            _, _, gs = separation(sqp_.shapes, X[1:n, :2], X[2 : n + 1, :2])
            _, _, g1 = separation(sqp_.shapes, X[1:2, :2])
            allowed = np.minimum(s.margin, g1[:, :1])
            need = np.full_like(gs, s.margin)
            need[:, :1] = allowed
            worst = max(worst, float(np.max(need - gs)))
    return worst


def plain_row_violation(sqp_: sqp.UnicycleSQP, X: np.ndarray) -> np.ndarray:
    """The replaced code (the two coefficients as separate rows)."""
    a0, a1 = sqp_._chk_a[0], sqp_._chk_a[1]
    x = X.ravel()[sqp_._chk_x]
    Ax = a0 * x[0] + a1 * x[1]
    v = np.maximum(sqp_._chk_lo - Ax, 0.0)
    if sqp_._chk_up is not None:
        v += np.maximum(Ax - sqp_._chk_up, 0.0)
    return v


def plain_stage_costs(s, X: list, H: list) -> tuple[float, float]:
    """The replaced code (a list of squared distances, then one loop per sum)."""
    d2 = []
    for x, h in zip(X, H, strict=True):
        rx, ry = x[0] - h[0], x[1] - h[1]
        d2.append(rx * rx + ry * ry)
    total = 0.0
    if s.objective == "2014":
        for e in d2:
            total += e
    else:
        c2 = s.comfort_distance**2
        for e in d2:
            total += abs(e - c2)
    band = 0.0
    if s.comfort == "soft" and len(d2) >= 2:
        lo_, hi_ = s.comfort_band
        acc = 0.0
        for e in d2[1:]:
            d = math.sqrt(e)
            acc += max(lo_ - d, 0.0) + max(d - hi_, 0.0)
        band = s.comfort_penalty * acc
    return s.w_position * total, band


def _sqp_iterates(objective, comfort, obstacles, seed, count=60):
    """An SQP on ``obstacles`` and roll-outs of random controls from states near them, with
    the QP values (and so the checked rows) built at each."""
    kw = {} if comfort is None else {"comfort": comfort}
    mpc = MPCPlanner(objective=objective, horizon=6, **kw)
    w = World("unicycle", 0.05, np.array([[-100.0, 100.0], [-100.0, 100.0]]), (), obstacles, {})
    mpc.reset(rng=np.random.default_rng(0), participant=Participant(0), world=w)
    rng = np.random.default_rng(seed)
    centres = [getattr(o, "center", None) for o in obstacles]
    centres = [c for c in centres if c is not None] or [np.zeros(2)]
    for _ in range(count):
        c = centres[rng.integers(len(centres))]
        p = c + rng.normal(scale=rng.choice([2.0, 6.0, 20.0]), size=2)
        robot = np.array([*p, rng.uniform(-np.pi, np.pi), rng.uniform(0.0, 2.0)])
        h = p + rng.normal(scale=2.0, size=2) + np.outer(np.arange(7), rng.normal(size=2))
        prob = mpc.problem(0.0, robot, Prediction(0.0, 0.5, mean=h[1:]), None)
        U0 = rng.normal(scale=[1.5, 0.6], size=(6, 2))
        yield mpc._sqp, prob, U0


@pytest.mark.parametrize("seed", range(3))
def test_sqp_violation_merit_and_stage_costs_equal_the_replaced_code(seed):
    rng = np.random.default_rng(seed)
    cases = [("2014", None), ("2015", None), ("2015", "hard"), ("2014", "soft")]
    checked = 0
    for obstacles in _obstacle_sets(rng)[:: 2 if seed else 1]:
        objective, comfort = cases[checked % len(cases)]
        for sq, prob, U0 in _sqp_iterates(objective, comfort, obstacles, seed):
            U, X, _, Xl = sq._clipped_rollout(prob.state, U0.tolist())
            sq._near, sq._near_shapes = sq._reachable_obstacles(prob.state)
            for n in (6, 2, 1):
                sq._templates(prob, n)
                _, _, A_vals, lo, up, _ = sq._values(prob, n, U, X, 1e-2)
                sq._check_coefficients(A_vals, lo, up)
                assert same(sq.violation(prob, n, X), plain_violation(sq, prob, n, X))
                assert same(sq._row_violation(X), plain_row_violation(sq, X))
                H = prob.human[1 : n + 1].tolist()
                assert same(sq._stage_costs(Xl[1 : n + 1], H),
                            plain_stage_costs(sq.s, Xl[1 : n + 1], H))  # fmt: skip
                checked += 1
    assert checked > 300


def test_one_separation_call_equals_three():
    # violation()'s merged call: way points as zero-length segments, beside the segments
    rng = np.random.default_rng(7)
    for obstacles in _obstacle_sets(rng):
        shapes = Shapes.from_obstacles(obstacles)
        for m in (1, 2, 5):
            P = rng.normal(scale=rng.choice([1.0, 5.0, 30.0]), size=(m + 2, 2))
            if m == 2:
                P[1, 1] = 0.0  # a zero coordinate: every call takes the segments' path
            a = np.concatenate([P[2:], P[1:-1], P[1:2]])
            b = np.concatenate([P[2:], P[2:], P[1:2]])
            _, _, g = separation(shapes, a, b)
            want = (separation(shapes, P[2:])[2], separation(shapes, P[1:-1], P[2:])[2],
                    separation(shapes, P[1:2])[2])  # fmt: skip
            assert same((g[:, :m], g[:, m : 2 * m], g[:, 2 * m :]), want)
