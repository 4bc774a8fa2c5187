"""Benchmark: our IMM / CV Kalman filter updates beside filterpy's, in the same run.

Run ``python bench/bench_imm.py [n_updates]``. Both sides filter the same noisy 20 Hz track
with the REFERENCE A parameters; a cycle is filterpy's ``predict(); update(z)`` against our
``update(Observation)`` (which also builds the returned ``Estimate``, with mode-conditioned
copies). Each side is timed best-of-5 and the outputs are checked to agree. Goal: IMM >= 4x.

The second table times the predictors (horizon 5 x 0.5 s, the accompany study's) on the
filtered estimates: our ``cv`` and ``imm`` ``predict`` against the same propagation with
filterpy (``KalmanFilter.predict()`` per step and mode from a copy of the state, then the
eq. (4a) mixture); each line prints the largest difference of the last prediction.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable

import numpy as np
from filterpy.kalman import IMMEstimator as FilterpyIMM
from filterpy.kalman import KalmanFilter

from hristudy.core.types import Estimate, Observation, Participant, World
from hristudy.plugins.estimators import (
    IMM3Estimator,
    IMMEstimator,
    IMMUKFEstimator,
    KalmanCV,
    cv_matrix,
    process_noise,
    turn_matrix,
)
from hristudy.plugins.predictors import CVPredictor, IMMPredictor

T = 0.05
REPEATS = 5
STEP, HORIZON = 0.5, 5  # the predictors' horizon (REFERENCE A)


def track(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Stamps and noisy fixes (sd 0.5 m) of a walk at 1.5 m/s with slow heading changes."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * T
    heading = 0.5 * np.sin(0.1 * t)
    vel = 1.5 * np.column_stack([np.cos(heading), np.sin(heading)])
    pos = np.cumsum(vel * T, axis=0) + rng.normal(0.0, 0.5, (n, 2))
    return t, pos


def filterpy_kf(F: np.ndarray, Q: np.ndarray, z0: np.ndarray) -> KalmanFilter:
    kf = KalmanFilter(dim_x=4, dim_z=2)
    kf.F, kf.Q, kf.R = F, Q, 0.25 * np.eye(2)
    kf.H = np.array([[1.0, 0, 0, 0], [0, 0, 1.0, 0]])
    kf.x = np.array([[z0[0]], [0.0], [z0[1]], [0.0]])
    kf.P = 5.0 * np.eye(4)
    return kf


def filterpy_imm(z0: np.ndarray) -> FilterpyIMM:
    cv = filterpy_kf(cv_matrix(T), process_noise(T, 2.5e-5, T), z0)
    turn = filterpy_kf(turn_matrix(0.1, T), process_noise(T, 5e-5, T), z0)
    return FilterpyIMM([cv, turn], [0.5, 0.5], np.array([[0.99, 0.01], [0.01, 0.99]]))


def best_time(run: Callable[[], object]) -> tuple[float, object]:
    best, out = float("inf"), None
    for _ in range(REPEATS):
        start = time.perf_counter()
        out = run()
        best = min(best, time.perf_counter() - start)
    return best, out


def run_ours(cls: type, t: np.ndarray, z: np.ndarray) -> Callable[[], np.ndarray]:
    world = World(robot_type="unicycle", dt=T, bounds=np.array([[0.0, 100.0], [0.0, 100.0]]))
    observations = [Observation(float(tk), zk) for tk, zk in zip(t, z, strict=True)]

    def run() -> np.ndarray:
        est = cls()
        est.reset(rng=np.random.default_rng(0), participant=Participant(id=0), world=world)
        est.update(observations[0])
        for obs in observations[1:]:
            e = est.update(obs)
        return e.mean

    return run


def run_filterpy(make: Callable[[np.ndarray], object], z: np.ndarray) -> Callable[[], np.ndarray]:
    def run() -> np.ndarray:
        f = make(z[0])
        for zk in z[1:]:
            f.predict()
            f.update(zk)
        return f.x[:, 0]

    return run


def estimates(cls: type, t: np.ndarray, z: np.ndarray) -> list[Estimate]:
    """Every estimate of ``cls`` on the track."""
    world = World(robot_type="unicycle", dt=T, bounds=np.array([[0.0, 100.0], [0.0, 100.0]]))
    est = cls()
    est.reset(rng=np.random.default_rng(0), participant=Participant(id=0), world=world)
    return [est.update(Observation(float(tk), zk)) for tk, zk in zip(t, z, strict=True)]


def run_predictor(predictor, ests: list[Estimate]) -> Callable[[], np.ndarray]:
    def run() -> np.ndarray:
        for e in ests:
            out = predictor.predict(e, e.t)
        return out.mean

    return run


def run_filterpy_predict(ests: list[Estimate], models) -> Callable[[], np.ndarray]:
    """filterpy's ``KalmanFilter.predict`` per mode and step; the eq. (4a) position mixture."""
    filters = []
    for F, Q in models:
        kf = KalmanFilter(dim_x=4, dim_z=2)
        kf.F, kf.Q = F, Q
        filters.append(kf)

    def run() -> np.ndarray:
        for e in ests:
            means = e.mode_means if e.mode_means is not None else e.mean[None]
            covs = e.mode_covs if e.mode_covs is not None else e.cov[None]
            mu = e.mode_probs if e.mode_probs is not None else np.ones(1)
            pos = np.empty((HORIZON, len(filters), 2))
            for j, kf in enumerate(filters):
                kf.x, kf.P = means[j][:, None].copy(), covs[j].copy()
                for k in range(HORIZON):
                    kf.predict()
                    pos[k, j] = kf.x[::2, 0]
            out = np.einsum("j,kjd->kd", mu, pos)
        return out

    return run


def predictors(n: int) -> None:
    t, z = track(n)
    imm_est = estimates(IMMEstimator, t, z)[1::10]  # one prediction per 10 updates (2 Hz)
    kf_est = estimates(KalmanCV, t, z)[1::10]
    cv_model = [(cv_matrix(STEP), process_noise(STEP, 2.5e-5, T))]
    imm_model = [*cv_model, (turn_matrix(0.1, STEP), process_noise(STEP, 5e-5, T))]
    cases = [
        ("CV predictor", CVPredictor(q_sigma=5e-3), kf_est, cv_model),
        ("IMM predictor", IMMPredictor(), imm_est, imm_model),
    ]
    print(f"\n{len(kf_est)} predictions of {HORIZON} x {STEP} s per run, best of {REPEATS}")
    print(f"{'predictor':<18}{'ours us/predict':>16}{'filterpy us/predict':>20}{'speed-up':>10}")
    for label, predictor, ests, models in cases:
        ours_s, ours_x = best_time(run_predictor(predictor, ests))
        ref_s, ref_x = best_time(run_filterpy_predict(ests, models))
        diff = float(np.max(np.abs(np.asarray(ours_x) - np.asarray(ref_x))))
        per = 1e6 / len(ests)
        print(
            f"{label:<18}{ours_s * per:>16.1f}{ref_s * per:>20.1f}{ref_s / ours_s:>9.1f}x"
            f"   (last prediction max |diff| {diff:.1e})"
        )


def main(n: int = 4000) -> None:
    t, z = track(n)
    cases = [
        ("IMM (cv + turn)", IMMEstimator, filterpy_imm),
        (
            "KF (cv)",
            KalmanCV,
            lambda z0: filterpy_kf(cv_matrix(T), process_noise(T, 2.5e-5, T), z0),
        ),
    ]
    print(f"{n - 1} updates per run, best of {REPEATS}; numpy {np.__version__}")
    print(f"{'filter':<18}{'ours us/update':>16}{'filterpy us/update':>20}{'speed-up':>10}")
    for label, cls, make in cases:
        ours_s, ours_x = best_time(run_ours(cls, t, z))
        ref_s, ref_x = best_time(run_filterpy(make, z))
        diff = float(np.max(np.abs(np.asarray(ours_x) - np.asarray(ref_x))))
        per = 1e6 / (n - 1)
        print(
            f"{label:<18}{ours_s * per:>16.1f}{ref_s * per:>20.1f}{ref_s / ours_s:>9.1f}x"
            f"   (final state max |diff| {diff:.1e})"
        )
    # beyond the paper: no filterpy counterpart (its IMM takes one fixed dt; the UKF modes are
    # checked against filterpy's UnscentedKalmanFilter in the tests)
    for label, cls in (("IMM3 (cv, +w, -w)", IMM3Estimator), ("IMM-UKF", IMMUKFEstimator)):
        ours_s, _ = best_time(run_ours(cls, t, z))
        print(f"{label:<18}{ours_s * 1e6 / (n - 1):>16.1f}{'-':>20}{'-':>10}")
    predictors(n)


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 4000)
