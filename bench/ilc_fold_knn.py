#!/usr/bin/env python3
"""How much position the WiFi of the other traces carries on ILC (issue 6).

Five-fold as in ilc_map_matching.sh (per floor, traces sorted by name, trace
i in fold i % 5): the scans of the other four folds are placed by linear
interpolation between their own waypoints (readings heard more than 3 s
before their scan left out) and form a fingerprint table; each held-out
waypoint after the first is located from the scan nearest it in time (within
3 s) by weighted KNN (k 5, mean |dBm| difference over the union of BSSIDs, a
missing reading -100 dBm, at least 3 shared). Prints per floor the KNN error
and how far the nearest fingerprint lies from the waypoint: the coverage.

Usage: bench/ilc_fold_knn.py [ILC_SITE_DIR]   (default ../shared/data/ilc/site2)
"""
import math
import os
import statistics
import sys

SITE = sys.argv[1] if len(sys.argv) > 1 else "../shared/data/ilc/site2"
MAX_AGE_MS = 3000


def load(path):
    waypoints, scans = [], {}
    with open(path, encoding="utf-8", errors="replace") as f:
        for line in f:
            a = line.rstrip("\n").split("\t")
            if len(a) < 2:
                continue
            if a[1] == "TYPE_WAYPOINT":
                waypoints.append((int(a[0]), float(a[2]), float(a[3])))
            elif a[1] == "TYPE_WIFI" and len(a) >= 7:
                t, last = int(a[0]), int(a[6])
                if t - last <= MAX_AGE_MS:
                    scans.setdefault(t, {})[a[3].lower()] = int(a[4])
    return waypoints, sorted(scans.items())


def where(waypoints, t):
    if t <= waypoints[0][0]:
        return waypoints[0][1:] if waypoints[0][0] - t <= MAX_AGE_MS else None
    if t >= waypoints[-1][0]:
        return waypoints[-1][1:] if t - waypoints[-1][0] <= MAX_AGE_MS else None
    for a, b in zip(waypoints, waypoints[1:]):
        if a[0] <= t <= b[0]:
            w = (t - a[0]) / (b[0] - a[0])
            return (a[1] + w * (b[1] - a[1]), a[2] + w * (b[2] - a[2]))
    return None


def distance(q, s):
    if len(set(q) & set(s)) < 3:
        return None
    keys = set(q) | set(s)
    return sum(abs(q.get(k, -100) - s.get(k, -100)) for k in keys) / len(keys)


def pct(v, p):
    return sorted(v)[int(p * (len(v) - 1))]


for floor in ("F3", "F4"):
    folder = os.path.join(SITE, floor, "path_data_files")
    traces = [load(os.path.join(folder, f)) for f in sorted(os.listdir(folder))]
    errors, cover = [], []
    for k in range(5):
        table = [(where(wp, t), s) for i, (wp, sc) in enumerate(traces) if i % 5 != k and wp
                 for t, s in sc]
        table = [(p, s) for p, s in table if p is not None]
        for i, (wp, sc) in enumerate(traces):
            if i % 5 != k or not sc:
                continue
            for tw, x, y in wp[1:]:
                t, scan = min(sc, key=lambda ts: abs(ts[0] - tw))
                if abs(t - tw) > MAX_AGE_MS:
                    continue
                near = sorted((d, p) for p, s in table for d in [distance(scan, s)] if d is not None)[:5]
                if not near:
                    continue
                w = [1 / (d + 1e-3) for d, _ in near]
                px = sum(wi * p[0] for wi, (_, p) in zip(w, near)) / sum(w)
                py = sum(wi * p[1] for wi, (_, p) in zip(w, near)) / sum(w)
                errors.append(math.hypot(px - x, py - y))
                cover.append(min(math.hypot(p[0] - x, p[1] - y) for p, _ in table))
    print(f"{floor}: {len(errors)} waypoints; KNN error mean {statistics.mean(errors):.2f} m, "
          f"median {pct(errors, 0.5):.2f}, p90 {pct(errors, 0.9):.2f}; nearest fingerprint "
          f"median {pct(cover, 0.5):.2f} m, p90 {pct(cover, 0.9):.2f}")
