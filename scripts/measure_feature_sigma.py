#!/usr/bin/env python3
"""Each feature source's measurement noise against the simulation's ground truth: the σ the estimator needs.

    PYTHONPATH=. .venv/bin/python scripts/measure_feature_sigma.py [--scenario sudden-start] [--speed 0.3]
        [--runs events:avf:2 events:tracker:4 classical:avf:30] [--seed 0]

Each run (``mode:source:lambda``) steps the closed loop and compares the centre of the features in use
(the mean of their four points, px) with the tracked robot's true centre in the same image (the
simulation's projection of the top's centre, ``Snapshot.target_px``); for the frame camera at its frame's
exposure midpoint (the truth interpolated between steps), in the frame camera's pixels. From the robot's
motion onset on, over the steps whose features are measured (stage 2 for events, new frames for the
frame camera), it prints: the bias (mean offset, px; the AVF's centre M lies behind the true centre on
the two-tone top), σ about that mean (px, per axis and radial), the packet-to-packet σ (the spread of
successive differences over √2: the white part), and the fraction of packets without features.
"""

from __future__ import annotations

import argparse

import numpy as np

from evservo.loop import DVS, ClosedLoop, load_scenario
from evservo.world.assets import RGB_FRAME as RGB


def measure(scenario, mode: str, source: str, lam: float) -> dict:
    sc = scenario.with_overrides(mode=mode, source=source, lambda_per_s=lam, lambda_classical_per_s=lam)
    loop = ClosedLoop(sc)
    onset = sc.target.motion_onset_s
    times, truth_rgb, res_dvs, frames = [], [], [], {}
    packets = without = 0
    try:
        for _ in range(int(round(sc.duration_s / loop.dt_s))):
            snap = loop.step()
            times.append(snap.sim_time_s)
            truth_rgb.append(snap.target_px[RGB])
            if snap.sim_time_s < onset or snap.lost:
                continue
            if mode == "classical" or snap.stage == 3:
                cur = loop.frame_source.current
                if cur is not None and cur.features is not None:
                    frames[cur.mid_s] = cur.features.points_px.mean(axis=0)
                continue
            packets += 1
            if snap.s_px is None:
                without += 1
            else:
                res_dvs.append(snap.s_px.mean(axis=0) - snap.target_px[DVS])
    finally:
        loop.close()
    if frames:
        t, tr = np.array(times), np.array(truth_rgb)
        mids = np.array(sorted(frames))
        truth = np.stack([np.interp(mids, t, tr[:, i]) for i in range(2)], axis=1)
        res = np.array([frames[m] for m in mids]) - truth
        camera = RGB
    else:
        res, camera = np.array(res_dvs).reshape(-1, 2), DVS
    out = {"run": f"{mode}:{source}:{lam:g}", "camera": camera, "n": len(res)}
    if len(res) > 2:
        d = np.diff(res, axis=0)
        out.update(
            bias_px=res.mean(axis=0).round(2).tolist(),
            sigma_px=res.std(axis=0).round(2).tolist(),
            sigma_radial_px=round(float(np.sqrt((res.var(axis=0)).sum() / 2)), 2),
            sigma_diff_px=(d.std(axis=0) / np.sqrt(2)).round(2).tolist(),
        )
    if packets:
        out["packets_without_features"] = round(without / packets, 3)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenario", default="sudden-start")
    ap.add_argument("--speed", type=float, default=0.3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--runs", nargs="+", default=["events:avf:2", "events:tracker:4", "classical:avf:30"])
    args = ap.parse_args()
    sc = load_scenario(args.scenario).with_overrides(speed_m_s=args.speed, seed=args.seed)
    for spec in args.runs:
        mode, source, lam = spec.split(":")
        print(measure(sc, mode, source, float(lam)), flush=True)


if __name__ == "__main__":
    main()
