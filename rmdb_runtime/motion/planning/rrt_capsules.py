"""The multi-subtree RRT of rrt.py compiled for capsule models (numba, nogil).

Same algorithm (Fig. 3.11 Algorithms 1-4 with the Fig. 3.13 search areas), but the validity
checker is the capsule model itself (the arrays behind robot.collision), so one search runs
without touching the interpreter: no GIL held while the executor ticks, and no per-edge Python
overhead. rrt.py stays the readable reference and the planner for any other state space (the
2-D grid worlds of the tests); this kernel is what the transition planner runs on the robot.
"""

from __future__ import annotations

import math
import time

import numba
import numpy as np

from ...robot.collision import first_collision, fk_segments_into
from .rrt import RRTConfig, RRTResult


@numba.njit(cache=True, nogil=True)
def workspace(template, model):
    """Buffers for _pose_free: the full pose, FK frames and capsule segments."""
    parent, origin, axis, channel, link_frame, link_a, link_b = model
    f = parent.shape[0]
    return (template.copy(), np.empty((f, 3, 3)), np.empty((f, 3)), np.empty((3, 3)),
            np.empty((link_frame.shape[0], 2, 3)))


@numba.njit(cache=True, nogil=True)
def _pose_free(x, ws, cols, model, radii, pairs):
    q, rot, pos, r, out = ws
    for j in range(cols.size):
        q[cols[j]] = x[j]
    parent, origin, axis, channel, link_frame, link_a, link_b = model
    seg = fk_segments_into(q, parent, origin, axis, channel, link_frame, link_a, link_b, rot, pos, r, out)
    return first_collision(seg, radii, pairs) < 0


@numba.njit(cache=True, nogil=True)
def _edge_free(a, b, ws, cols, model, radii, pairs, reach, tol):
    """Straight edge a-b sampled so no surface point moves more than tol between samples.

    Samples are visited coarse to fine (the end point, then odd multiples of halving strides),
    so a blocked edge is usually rejected after a few checks instead of after walking up to
    the obstacle; a free edge costs the same n checks either way.
    """
    bound = 0.0
    for j in range(cols.size):
        bound += abs(b[j] - a[j]) * reach[j]
    n = max(1, int(math.ceil(bound / tol)))
    x = np.empty(a.size)
    for j in range(a.size):
        x[j] = b[j]
    if not _pose_free(x, ws, cols, model, radii, pairs):
        return False
    stride = 1
    while stride * 2 < n:
        stride *= 2
    while stride >= 1:
        for s in range(stride, n, 2 * stride):  # each 1..n-1 once: s = stride * odd
            f = s / n
            for j in range(a.size):
                x[j] = a[j] + f * (b[j] - a[j])
            if not _pose_free(x, ws, cols, model, radii, pairs):
                return False
        stride //= 2
    return True


@numba.njit(cache=True, nogil=True)
def _find(comp, t):
    while comp[t] != t:
        comp[t] = comp[comp[t]]
        t = comp[t]
    return t


@numba.njit(cache=True, nogil=True)
def _nearest(nodes, tree_of, n, t, x):
    best, best_d = -1, 1e300
    for i in range(n):
        if tree_of[i] != t:
            continue
        d = 0.0
        for j in range(x.size):
            e = nodes[i, j] - x[j]
            d += e * e
        if d < best_d:
            best, best_d = i, d
    return best


@numba.njit(cache=True, nogil=True)
def _grow(nodes, parent, tree_of, n, start, target, tree, step, max_nodes, ws, cols, model,
          radii, pairs, reach, tol, new):
    """EXTEND, greedily: step from node `start` toward `target` while the edges are free (at
    most until it is reached). Returns the index of the last node added, or -1."""
    dim = target.size
    last = -1
    cur = start
    while n < max_nodes:
        dist = 0.0
        for j in range(dim):
            dist += (target[j] - nodes[cur, j]) ** 2
        dist = math.sqrt(dist)
        if dist < 1e-9:
            break
        f = min(1.0, step / dist)
        for j in range(dim):
            new[j] = nodes[cur, j] + f * (target[j] - nodes[cur, j])
        if not _edge_free(nodes[cur], new, ws, cols, model, radii, pairs, reach, tol):
            break
        nodes[n] = new
        parent[n] = cur
        tree_of[n] = tree
        cur = n
        last = n
        n += 1
        if f >= 1.0:
            break
    return last


@numba.njit(cache=True, nogil=True)
def _search(q_init, q_goal, lo, hi, template, cols, model, radii, pairs, reach, tol,
            step, connect, n_sub, max_nodes, goal_bias, deadline_ns, seed):
    """One search area. Returns (nodes, parent, n, joins (J, 2), n_joins, connected)."""
    np.random.seed(seed)
    ws = workspace(template, model)
    dim = q_init.size
    cap = max_nodes + n_sub + 8
    nodes = np.empty((cap, dim))
    parent = np.full(cap, -1, np.int64)
    tree_of = np.empty(cap, np.int64)
    joins = np.empty((4 * cap, 2), np.int64)
    nj = 0
    comp = np.arange(n_sub)
    nodes[0] = q_init
    nodes[1] = q_goal
    tree_of[0] = 0
    tree_of[1] = 1
    n = 2
    tries = 0
    x = np.empty(dim)
    while n < n_sub and tries < 400:  # random valid roots (BUILD_SUBTREES)
        tries += 1
        for j in range(dim):
            x[j] = lo[j] + np.random.random() * (hi[j] - lo[j])
        if _pose_free(x, ws, cols, model, radii, pairs):
            nodes[n] = x
            tree_of[n] = n
            n += 1
    n_trees = n
    d0 = 0.0
    for j in range(dim):
        d0 += (q_goal[j] - q_init[j]) ** 2
    if math.sqrt(d0) <= connect and _edge_free(q_init, q_goal, ws, cols, model, radii, pairs, reach, tol):
        joins[nj, 0], joins[nj, 1] = 0, 1
        nj += 1
        comp[_find(comp, 0)] = _find(comp, 1)
    target = np.empty(dim)
    new = np.empty(dim)
    rounds = 0
    while _find(comp, 0) != _find(comp, 1) and n < max_nodes:
        rounds += 1
        if deadline_ns > 0 and rounds % 16 == 0:
            with numba.objmode(now="int64"):  # briefly takes the GIL to read the clock
                now = time.perf_counter_ns()
            if now > deadline_ns:
                break
        for t in range(n_trees):
            if np.random.random() < goal_bias:
                other = 1 if _find(comp, t) == _find(comp, 0) else 0
                target[:] = nodes[other]
            else:
                for j in range(dim):
                    target[j] = lo[j] + np.random.random() * (hi[j] - lo[j])
            near = _nearest(nodes, tree_of, n, t, target)
            i = _grow(nodes, parent, tree_of, n, near, target, t, step, max_nodes, ws, cols,
                      model, radii, pairs, reach, tol, new)
            if i < 0:
                continue
            n = i + 1
            # SEARCH_AND_CHECK: every other subtree grows greedily toward the new node (the
            # RRT-Connect "connect" step) and joins it when it gets within `connect`
            for tj in range(n_trees):
                if tj == t or _find(comp, tj) == _find(comp, t):
                    continue
                m = _nearest(nodes, tree_of, n, tj, nodes[i])
                last = _grow(nodes, parent, tree_of, n, m, nodes[i], tj, step, max_nodes, ws,
                             cols, model, radii, pairs, reach, tol, new)
                if last >= 0:
                    n = last + 1
                    m = last
                dd = 0.0
                for j in range(dim):
                    dd += (nodes[m, j] - nodes[i, j]) ** 2
                if math.sqrt(dd) <= connect and nj < joins.shape[0] and \
                        _edge_free(nodes[i], nodes[m], ws, cols, model, radii, pairs, reach, tol):
                    joins[nj, 0], joins[nj, 1] = i, m
                    nj += 1
                    comp[_find(comp, t)] = _find(comp, tj)
            if _find(comp, 0) == _find(comp, 1) or n >= max_nodes:
                break
    return nodes, parent, n, joins, nj, _find(comp, 0) == _find(comp, 1)


@numba.njit(cache=True, nogil=True)
def _dijkstra(nodes, parent, n, joins, nj):
    """Shortest path 0 -> 1 over tree edges and joins (O(V^2): V is at most a few thousand)."""
    dist = np.full(n, np.inf)
    prev = np.full(n, -1, np.int64)
    done = np.zeros(n, np.bool_)
    # adjacency as edge lists
    m = 0
    for i in range(n):
        if parent[i] >= 0:
            m += 1
    ea = np.empty(2 * (m + nj), np.int64)
    eb = np.empty(2 * (m + nj), np.int64)
    k = 0
    for i in range(n):
        if parent[i] >= 0:
            ea[k], eb[k] = i, parent[i]
            ea[k + 1], eb[k + 1] = parent[i], i
            k += 2
    for j in range(nj):
        ea[k], eb[k] = joins[j, 0], joins[j, 1]
        ea[k + 1], eb[k + 1] = joins[j, 1], joins[j, 0]
        k += 2
    order = np.argsort(ea[:k])
    ea_s, eb_s = ea[order], eb[order]
    start = np.searchsorted(ea_s, np.arange(n + 1))
    dist[0] = 0.0
    for _ in range(n):
        u, best = -1, np.inf
        for i in range(n):
            if not done[i] and dist[i] < best:
                u, best = i, dist[i]
        if u < 0 or u == 1:
            break
        done[u] = True
        for e in range(start[u], start[u + 1]):
            v = eb_s[e]
            w = 0.0
            for j in range(nodes.shape[1]):
                w += (nodes[u, j] - nodes[v, j]) ** 2
            w = math.sqrt(w) + 1e-12
            if dist[u] + w < dist[v]:
                dist[v] = dist[u] + w
                prev[v] = u
    if not np.isfinite(dist[1]):
        return np.empty((0, nodes.shape[1]))
    count, v = 1, 1
    while v != 0:
        v = prev[v]
        count += 1
    path = np.empty((count, nodes.shape[1]))
    v = 1
    for i in range(count - 1, -1, -1):
        path[i] = nodes[v]
        v = prev[v] if v != 0 else 0
    return path


@numba.njit(cache=True, nogil=True)
def _path_free(path, template, cols, model, radii, pairs, reach, tol):
    ws = workspace(template, model)
    for i in range(path.shape[0] - 1):
        if not _edge_free(path[i], path[i + 1], ws, cols, model, radii, pairs, reach, tol):
            return False
    return True


@numba.njit(cache=True, nogil=True)
def _shortcut(path, template, cols, model, radii, pairs, reach, tol, iters, seed):
    np.random.seed(seed + 7919)
    ws = workspace(template, model)
    keep = np.ones(path.shape[0], np.bool_)
    for _ in range(iters):
        idx = np.flatnonzero(keep)
        if idx.size <= 2:
            break
        a = np.random.randint(0, idx.size)
        b = np.random.randint(0, idx.size)
        if a > b:
            a, b = b, a
        if b - a < 2:
            continue
        if _edge_free(path[idx[a]], path[idx[b]], ws, cols, model, radii, pairs, reach, tol):
            keep[idx[a + 1:b]] = False
    return path[keep]


class CapsuleRRT:
    """multi_subtree_rrt(...) for a SelfCollisionChecker's model: C-space = `cols` (channels
    of the 42-frame), the other channels fixed at `template`."""

    def __init__(self, checker, lazy_factor: float = 3.0):
        """lazy_factor: the search checks edges this many times coarser and verifies the
        final path at full resolution (a lazy collision check); 1 disables it."""
        self.checker = checker
        self.lazy_factor = lazy_factor
        self.lazy_misses = 0  # coarse paths that failed the full check (searched again)

    def plan(self, q_init, q_goal, lower, upper, template, cols, cfg: RRTConfig,
             tolerance_m: float, seed: int = 0, budget_s: float | None = None) -> RRTResult:
        ch = self.checker
        t0 = time.perf_counter()
        deadline = 0 if budget_s is None else time.perf_counter_ns() + int(budget_s * 1e9)
        reach = ch._reach_m[cols]
        q_init, q_goal = np.asarray(q_init, float), np.asarray(q_goal, float)
        margin, total = cfg.margin, 0
        for area in range(cfg.max_widen + 1):
            full = area == cfg.max_widen
            lo = lower if full else np.maximum(lower, np.minimum(q_init, q_goal) - margin)
            hi = upper if full else np.minimum(upper, np.maximum(q_init, q_goal) + margin)
            # lazy first: search with edges checked `lazy_factor` times coarser, then verify
            # the found path at full resolution; if an edge fails, search again at full
            for tol in ((tolerance_m * self.lazy_factor, tolerance_m) if self.lazy_factor > 1
                        else (tolerance_m,)):
                nodes, parent, n, joins, nj, ok = _search(
                    q_init, q_goal, lo, hi, template, cols, ch._model, ch.radii, ch.pairs, reach,
                    tol, cfg.step, cfg.connect, cfg.n_subtrees, cfg.max_nodes, cfg.goal_bias,
                    deadline, seed + area)
                total += n
                if not ok:
                    continue
                path = _dijkstra(nodes, parent, n, joins, nj)
                if path.shape[0] and (tol == tolerance_m or _path_free(
                        path, template, cols, ch._model, ch.radii, ch.pairs, reach, tolerance_m)):
                    path = _shortcut(path, template, cols, ch._model, ch.radii, ch.pairs, reach,
                                     tolerance_m, cfg.smooth_iters, seed)
                    return RRTResult(path, total, area + 1, time.perf_counter() - t0, nj)
                self.lazy_misses += 1
            if deadline and time.perf_counter_ns() > deadline:
                break
            margin *= cfg.widen
        return RRTResult(None, total, area + 1, time.perf_counter() - t0, 0)

    def warm_up(self) -> None:
        """Compile (or load from the on-disk cache) before anything time-critical."""
        robot = self.checker.robot
        cols = robot.model_channels[:2].astype(np.int64)
        q = robot.neutral[cols]
        self.plan(q, q + 0.01, robot.lower[cols], robot.upper[cols], robot.neutral, cols,
                  RRTConfig(max_nodes=20), 0.02)
