#!/usr/bin/env python3
"""The floor of Plaza1's beacon error under iloc's range model (issue 6).

Holds the robot at its ground-truth path (GT rows, linear in time) and solves
only the beacons and one range calibration r = s d + o by Gauss-Newton with
a Huber weight at 1 m: what the beacons would be if the trajectory were
perfect. Also prints how long the odometry is against the truth over 10 m
chords: the scale an estimated range scale cannot tell apart from it.

Usage: bench/plaza_oracle.py [PREFIX]   (default ../shared/data/plaza/Plaza1)
"""
import bisect
import math
import statistics
import sys

P = sys.argv[1] if len(sys.argv) > 1 else "../shared/data/plaza/Plaza1"


def rows(path):
    with open(path) as f:
        return [list(map(float, line.split())) for line in f if line.strip()]


gt, dr, td = rows(P + "_GT.txt"), rows(P + "_DR.txt"), sorted(rows(P + "_TD.txt"))
truth = {int(r[0]): (r[1], r[2]) for r in rows(P + "_TL.txt")}
times = [g[0] for g in gt]


def at(t):
    i = min(max(bisect.bisect_left(times, t), 1), len(gt) - 1)
    a, b = gt[i - 1], gt[i]
    w = min(max((t - a[0]) / (b[0] - a[0]), 0.0), 1.0)
    return (a[1] + w * (b[1] - a[1]), a[2] + w * (b[2] - a[2]))


meas = [(at(t), int(b), r) for t, _, b, r in td]
ids = sorted(truth)
# Parameters: x, y per beacon, then s, o. Start 3 m off each beacon.
x = [v for b in ids for v in (truth[b][0] + 3.0, truth[b][1] - 3.0)] + [1.0, 0.0]
n = len(x)
for _ in range(50):
    H = [[0.0] * n for _ in range(n)]
    g = [0.0] * n
    for (px, py), b, r in meas:
        k = 2 * ids.index(b)
        dx, dy = x[k] - px, x[k + 1] - py
        d = max(math.hypot(dx, dy), 1e-6)
        e = x[-2] * d + x[-1] - r
        w = 1.0 if abs(e) < 1.0 else 1.0 / abs(e)
        J = {k: x[-2] * dx / d, k + 1: x[-2] * dy / d, n - 2: d, n - 1: 1.0}
        for i, ji in J.items():
            g[i] += w * ji * e
            for j, jj in J.items():
                H[i][j] += w * ji * jj
    # Solve H step = -g (Gaussian elimination with partial pivoting).
    A = [H[i] + [-g[i]] for i in range(n)]
    for c in range(n):
        piv = max(range(c, n), key=lambda i: abs(A[i][c]))
        A[c], A[piv] = A[piv], A[c]
        for i in range(c + 1, n):
            f = A[i][c] / A[c][c]
            for j in range(c, n + 1):
                A[i][j] -= f * A[c][j]
    step = [0.0] * n
    for i in reversed(range(n)):
        step[i] = (A[i][n] - sum(A[i][j] * step[j] for j in range(i + 1, n))) / A[i][i]
    x = [a + b for a, b in zip(x, step)]
    if max(abs(v) for v in step) < 1e-9:
        break
err = [math.hypot(x[2 * i] - truth[b][0], x[2 * i + 1] - truth[b][1]) for i, b in enumerate(ids)]
print(f"ground-truth path held: range scale {x[-2]:.4f}, offset {x[-1]:.3f} m; beacon errors "
      + ", ".join(f"{e:.3f}" for e in err) + f" m; RMSE {math.sqrt(sum(e * e for e in err) / len(err)):.3f} m")
# Odometry against the truth over 10 m chords (the truth's heading is the odometry's own).
th, px, py, walked, path = gt[0][3], gt[0][1], gt[0][2], 0.0, [(gt[0][1], gt[0][2], 0.0)]
for _, dist, dtheta in dr:
    px, py = px + dist * math.cos(th), py + dist * math.sin(th)
    th += dtheta
    walked += abs(dist)
    path.append((px, py, walked))
ratios, i = [], 0
while True:
    j = i
    while j < len(path) - 1 and path[j][2] - path[i][2] < 10.0:
        j += 1
    if j >= min(len(path), len(gt)) - 1:
        break
    d_odo = math.hypot(path[j][0] - path[i][0], path[j][1] - path[i][1])
    if d_odo > 8.0:  # straight enough
        ratios.append(math.hypot(gt[j][1] - gt[i][1], gt[j][2] - gt[i][2]) / d_odo)
    i = j
print(f"truth / odometry over {len(ratios)} chords of 10 m: {statistics.mean(ratios):.4f} "
      f"(sd {statistics.pstdev(ratios):.4f})")
