"""Retrieval of similar motions by one of the four methods of Table 4.1.

  bomf        (a) Bag-of-motion-features on f, then DP refinement of each retrieved span (3.4.2)
  matchweb-p  (b) Match Web: DP matching on the marker positions p
  matchweb-f  (c) Match Web on the motion feature f
  bof-p       (d) Bag-of-features on p with K = 60 (Raptis et al.)

Histogram methods score every window of 1..5 s shifted by 0.2 s (4.1.1) with eq. 3.9 and keep,
among overlapping windows, the best (4.1.2). DP methods take the local minima of the
subsequence-DTW cost. Either way the result is a ranked list of spans.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numba
import numpy as np

from ..mocap.marker_sequence import MarkerSequence
from .bag_of_features import BagOfFeatures, Factor, cumulative_weights, intersection_scores, pyramid_histograms
from .features import A_FACTORS, M_FACTORS, FeatureConfig, motion_features, pose_features
from .match_web import match_regions, refine_spans

METHODS = ("bomf", "matchweb-p", "matchweb-f", "bof-p")


@dataclass(frozen=True)
class RetrievalConfig:
    k_m: int = 4                       # clusters per movement factor (4.1.1)
    k_a: int = 6                       # clusters per appearance factor
    k_p: int = 60                      # clusters for method (d)
    window_s: tuple = (1.0, 2.0, 3.0, 4.0, 5.0)
    shift_s: float = 0.2
    levels: int = 2                    # temporal pyramid levels L (Fig. 3.4 draws three levels)
    min_valid_share: float = 0.8       # windows with more untracked frames are not scored
    max_overlap: float = 0.5           # overlap (of the shorter span) that makes two spans one
    max_candidates: int = 30_000       # windows ranked per query before suppression
    refine: bool = True                # DP refinement of retrieved spans (method a)
    refine_top: int = 200              # how many of the best spans to refine
    refine_margin_s: float = 1.0
    refine_min_inside: float = 0.5     # share of a refined region inside its window
    rerank: bool = True                # order refined spans by their DP cost (3.4.2)
    min_match_share: float = 0.5       # a DP region is at least this share of the query's length
    dp_scale_group: int = 10           # scales averaged together for the DP distance on f
    dp_movement_weight: float = 0.25   # movement block vs appearance block in the DP distance
    soft: float = 5.0                  # bomf's kernel-codebook width, in units of the median
                                       # distance to the nearest centre (0: hard, the thesis)
    soft_p: float = 0.0                # the same for method (d) (0: hard, as Raptis et al.)
    expand: int = 0                    # bomf: re-rank with the K best refined spans as extra
                                       # queries (pseudo-relevance feedback; 0: off, the thesis)
    expand_margin_s: float = 0.5       # how far those extra DP matches may move a boundary
    seed: int = 0


@dataclass(frozen=True)
class Span:
    recording: int
    start: int       # frames at the database rate, [start, stop)
    stop: int
    score: float     # higher is more similar


@dataclass
class _Rec:
    seq: MarkerSequence
    feat: np.ndarray
    valid: np.ndarray
    dp_feat: np.ndarray | None = None


def _uses_f(method: str) -> bool:
    return method in ("bomf", "matchweb-f")


class MotionIndex:
    """Build once over many recordings, then query with spans of any capture."""

    def __init__(self, method: str = "bomf", cfg: RetrievalConfig = RetrievalConfig(),
                 feature_cfg: FeatureConfig = FeatureConfig()):
        if method not in METHODS:
            raise ValueError(f"unknown method {method!r}; one of {', '.join(METHODS)}")
        self.method = method
        self.cfg = cfg
        self.feature_cfg = feature_cfg
        self.timings_s: dict[str, float] = {}

    # ---- features ------------------------------------------------------------------------
    def features(self, seq: MarkerSequence) -> tuple[np.ndarray, np.ndarray]:
        if _uses_f(self.method):
            return motion_features(seq, self.feature_cfg)
        return pose_features(seq)

    def _dp_features(self, feat: np.ndarray) -> np.ndarray:
        """Per-dimension z-scores for the DP frame distance. For f, neighbouring scales are
        averaged in groups of `dp_scale_group` (the 40 scales are strongly correlated: the
        distance barely changes and the DP runs 4x faster), and the movement block is scaled
        to weigh as much as the 9-D appearance block (unscaled, the spectra drown it)."""
        z = (feat - self.mean_) / self.std_
        z = np.where(np.isfinite(z), z, 0.0)
        if not _uses_f(self.method):
            return np.ascontiguousarray(z)
        n = self.feature_cfg.n_scales
        g = self.cfg.dp_scale_group if n % self.cfg.dp_scale_group == 0 else 1
        m = z[:, :3 * n].reshape(len(z), 3, n // g, g).mean(axis=3).reshape(len(z), -1)
        a = z[:, 3 * n:]
        m *= self.cfg.dp_movement_weight * np.sqrt(a.shape[1] / m.shape[1])
        return np.ascontiguousarray(np.concatenate([m, a], axis=1))

    # ---- build ---------------------------------------------------------------------------
    def build(self, sequences: list[MarkerSequence], progress=None) -> "MotionIndex":
        t0 = time.perf_counter()
        self.recs_ = []
        for k, s in enumerate(sequences):
            f, v = self.features(s)
            self.recs_.append(_Rec(s, f, v))
            if progress is not None:
                progress(k + 1, len(sequences))
        t1 = time.perf_counter()
        allf = np.concatenate([r.feat for r in self.recs_])
        self.mean_ = np.nanmean(allf, axis=0)
        self.std_ = np.nanstd(allf, axis=0) + 1e-6
        if self.method in ("bomf", "bof-p"):
            self._build_windows()
        else:
            for r in self.recs_:
                r.dp_feat = self._dp_features(r.feat)
        if self.method == "bomf":
            for r in self.recs_:
                r.dp_feat = self._dp_features(r.feat)
            lens = np.array([len(r.feat) for r in self.recs_], dtype=np.int64)
            self.rec_len_ = lens
            self.rec_offset_ = np.concatenate([[0], np.cumsum(lens)[:-1]]).astype(np.int64)
            self.dp_all_ = np.ascontiguousarray(np.concatenate([r.dp_feat for r in self.recs_]))
            self.valid_all_ = np.concatenate([r.valid for r in self.recs_])
        t2 = time.perf_counter()
        self.timings_s = {"features": t1 - t0, "index": t2 - t1, "total": t2 - t0}
        self.n_frames_ = int(sum(len(r.feat) for r in self.recs_))
        return self

    def _factors(self, dim: int) -> list[Factor]:
        if self.method == "bof-p":
            return [Factor("p", 0, dim, self.cfg.k_p)]
        sl = self.feature_cfg.factor_slices()
        return ([Factor(n, sl[n].start, sl[n].stop, self.cfg.k_m) for n in M_FACTORS]
                + [Factor(n, sl[n].start, sl[n].stop, self.cfg.k_a) for n in A_FACTORS])

    def _build_windows(self) -> None:
        cfg = self.cfg
        dim = self.recs_[0].feat.shape[1]
        soft = cfg.soft if self.method == "bomf" else cfg.soft_p
        self.bag_ = BagOfFeatures(self._factors(dim), levels=cfg.levels, seed=cfg.seed, soft=soft)
        self.bag_.fit([r.feat for r in self.recs_])
        rate = self.recs_[0].seq.rate_hz
        shift = max(1, int(round(cfg.shift_s * rate)))
        lengths = [int(round(w * rate)) for w in cfg.window_s]
        rows, meta = [], []
        for k, r in enumerate(self.recs_):
            cum = cumulative_weights(self.bag_.weights(r.feat))
            valid_cum = np.concatenate([[0], np.cumsum(r.valid)])
            for length in lengths:
                starts = np.arange(0, len(r.feat) - length + 1, shift)
                if len(starts) == 0:
                    continue
                stops = starts + length
                keep = (valid_cum[stops] - valid_cum[starts]) >= cfg.min_valid_share * length
                starts, stops = starts[keep], stops[keep]
                rows.append(pyramid_histograms(cum, starts, stops, cfg.levels))
                meta.append(np.stack([np.full(len(starts), k), starts, stops], axis=1))
        self.rows_ = np.concatenate(rows) if rows else np.zeros((0, 1), np.float32)
        self.meta_ = np.concatenate(meta).astype(np.int64) if meta else np.zeros((0, 3), np.int64)

    # ---- query ---------------------------------------------------------------------------
    def query_features(self, seq: MarkerSequence, start: int, stop: int) -> np.ndarray:
        """Features of a span, computed over the whole capture so the wavelets see context."""
        f, _ = self.features(seq)
        return f[start:stop]

    def query(self, qfeat: np.ndarray, allowed: np.ndarray | None = None, top: int | None = None) -> list[Span]:
        """Ranked spans for a query's features; `allowed` masks recordings (leave-one-out)."""
        allowed = np.ones(len(self.recs_), bool) if allowed is None else np.asarray(allowed, bool)
        if self.method in ("bomf", "bof-p"):
            spans = self._query_windows(qfeat, allowed)
        else:
            spans = self._query_dp(qfeat, allowed)
        return spans[:top] if top else spans

    def _query_windows(self, qfeat, allowed) -> list[Span]:
        cfg = self.cfg
        cum = cumulative_weights(self.bag_.weights(qfeat))
        q = pyramid_histograms(cum, np.array([0]), np.array([len(qfeat)]), cfg.levels)[0]
        scores = intersection_scores(q, self.rows_, cfg.levels, self.bag_.n_bins)
        scores[~allowed[self.meta_[:, 0]]] = -np.inf
        cap = self.cfg.max_candidates
        if cap and len(scores) > cap:   # only the best windows can survive suppression anyway
            top = np.argpartition(-scores, cap)[:cap]
            order = top[np.argsort(-scores[top], kind="stable")]
        else:
            order = np.argsort(-scores, kind="stable")
        order = order[np.isfinite(scores[order])]
        keep = _suppress(order, self.meta_, len(self.recs_), cfg.max_overlap)
        spans = [Span(int(self.meta_[i, 0]), int(self.meta_[i, 1]), int(self.meta_[i, 2]), float(scores[i]))
                 for i in keep]
        if self.method == "bomf" and cfg.refine:
            spans = self._refine(qfeat, spans)
        return spans

    def _refine(self, qfeat, spans: list[Span]) -> list[Span]:
        """Coarse-to-fine (3.4.2): the histograms limit the search to the best `refine_top`
        windows; DP matching then fits each one's boundaries and, with `rerank`, its cost
        orders them (Match Web's similarity, inside the region the histograms found)."""
        if not spans:
            return spans
        q = np.ascontiguousarray(self._dp_features(qfeat))
        rate = self.recs_[0].seq.rate_hz
        margin = int(round(self.cfg.refine_margin_s * rate))
        min_len = max(2, int(self.cfg.min_match_share * len(q)))
        head = spans[:self.cfg.refine_top]
        rows = np.array([(s.recording, s.start, s.stop) for s in head], dtype=np.int64)
        res = refine_spans(q, self.dp_all_, self.valid_all_, self.rec_offset_, self.rec_len_,
                           rows, margin, min_len, self.cfg.refine_min_inside)
        refined = [Span(s.recording, int(a), int(b), s.score if not self.cfg.rerank else -float(c))
                   for s, (a, b, c) in zip(head, res)]
        if self.cfg.rerank:
            order = np.argsort([-x.score for x in refined], kind="stable")
            refined = [refined[i] for i in order]
            meta = np.array([(x.recording, x.start, x.stop) for x in refined], dtype=np.int64)
            keep = _suppress(np.arange(len(refined)), meta, len(self.recs_), self.cfg.max_overlap)
            refined = [refined[i] for i in keep]
            if self.cfg.expand:
                refined = self._expand(refined)
            floor = min((x.score for x in refined if np.isfinite(x.score)), default=0.0)
            tail = [Span(s.recording, s.start, s.stop, floor - 1.0 - k) for k, s in
                    enumerate(spans[self.cfg.refine_top:])]
            return refined + tail
        return refined + spans[self.cfg.refine_top:]

    def _expand(self, refined: list[Span]) -> list[Span]:
        """Pseudo-relevance feedback (beyond the thesis): the `expand` best refined spans, other
        people's performances of what the query most likely is, each DP-match the refined
        spans too; the mean of all the costs orders them. A query by one person then ranks a
        second person's style of the gesture higher."""
        rows = np.array([(s.recording, s.start, s.stop) for s in refined], dtype=np.int64)
        margin = int(round(self.cfg.expand_margin_s * self.recs_[0].seq.rate_hz))
        costs = [np.array([-s.score for s in refined])]
        for s in refined[:self.cfg.expand]:
            off = self.rec_offset_[s.recording]
            q = np.ascontiguousarray(self.dp_all_[off + s.start:off + s.stop])
            min_len = max(2, int(self.cfg.min_match_share * len(q)))
            res = refine_spans(q, self.dp_all_, self.valid_all_, self.rec_offset_, self.rec_len_,
                               rows, margin, min_len, self.cfg.refine_min_inside)
            costs.append(res[:, 2])
        c = np.vstack(costs)
        with np.errstate(invalid="ignore"):
            fused = np.nanmean(np.where(np.isfinite(c), c, np.nan), axis=0)
        fused = np.where(np.isfinite(fused), fused, np.inf)
        order = np.argsort(fused, kind="stable")
        return [Span(refined[i].recording, refined[i].start, refined[i].stop, -float(fused[i])) for i in order]

    def _query_dp(self, qfeat, allowed) -> list[Span]:
        q = self._dp_features(qfeat)
        min_len = max(2, int(self.cfg.min_match_share * len(q)))
        rows = []
        for k, r in enumerate(self.recs_):
            if not allowed[k]:
                continue
            reg = match_regions(q, r.dp_feat, r.valid, min_len)
            if len(reg):
                rows.append(np.column_stack([np.full(len(reg), k), reg]))
        if not rows:
            return []
        allr = np.concatenate(rows)
        order = np.argsort(allr[:, 3], kind="stable")
        meta = allr[:, :3].astype(np.int64)
        keep = _suppress(order, meta, len(self.recs_), self.cfg.max_overlap)
        return [Span(int(meta[i, 0]), int(meta[i, 1]), int(meta[i, 2]), -float(allr[i, 3])) for i in keep]


@numba.njit(cache=True, nogil=True)
def _suppress_kernel(order, meta, n_recs, max_overlap):
    cap = len(order)
    acc_start = np.empty(cap, dtype=np.int64)
    acc_stop = np.empty(cap, dtype=np.int64)
    acc_next = np.full(cap, -1, dtype=np.int64)
    head = np.full(n_recs, -1, dtype=np.int64)
    keep = np.empty(cap, dtype=np.int64)
    n_keep = 0
    for idx in order:
        rec, a, b = meta[idx, 0], meta[idx, 1], meta[idx, 2]
        ok = True
        p = head[rec]
        while p >= 0:
            inter = min(b, acc_stop[p]) - max(a, acc_start[p])
            if inter > 0 and inter >= max_overlap * min(b - a, acc_stop[p] - acc_start[p]):
                ok = False
                break
            p = acc_next[p]
        if ok:
            acc_start[n_keep] = a
            acc_stop[n_keep] = b
            acc_next[n_keep] = head[rec]
            head[rec] = n_keep
            keep[n_keep] = idx
            n_keep += 1
    return keep[:n_keep]


def _suppress(order, meta, n_recs, max_overlap) -> np.ndarray:
    """Greedy non-maximum suppression: a span overlapping a better one by `max_overlap` of the
    shorter of the two is the same motion and is dropped."""
    return _suppress_kernel(np.asarray(order, np.int64), meta, n_recs, float(max_overlap))
