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
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass, replace

import numba
import numpy as np

from ..mocap.marker_sequence import MarkerSequence
from .bag_of_features import (BagOfFeatures, Factor, cumulative_weights, intersection_scores_quantised,
                              pyramid_histograms)
from .features import A_FACTORS, M_FACTORS, FeatureConfig, motion_features, pose_features
from .match_web import fused_match_regions, refine_spans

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

    def with_assignment(self, assignment: str, width: float = 5.0) -> "RetrievalConfig":
        """The same for every histogram method: 'hard' (the thesis, Raptis et al.) or 'soft'
        (kernel codebook of `width` median nearest-centre distances) for bomf and bof-p alike."""
        if assignment not in ASSIGNMENTS:
            raise ValueError(f"unknown assignment {assignment!r}; one of {', '.join(ASSIGNMENTS)}")
        w = 0.0 if assignment == "hard" else float(width)
        if assignment == "soft" and w <= 0:
            raise ValueError(f"soft assignment needs a width > 0, got {width}")
        return replace(self, soft=w, soft_p=w)


ASSIGNMENTS = ("hard", "soft")
EXCLUDE_MARGIN = 20          # spans made beyond `top`, for those an exclusion drops after refinement


def describe(method: str, cfg: RetrievalConfig, feature_cfg: FeatureConfig = FeatureConfig()) -> dict:
    """The whole retrieval configuration of one method as plain JSON: every field, plus what
    applies to the method (its K, its assignment and width, whether it refines)."""
    out = asdict(cfg)
    out["window_s"] = list(cfg.window_s)
    out["feature"] = asdict(feature_cfg)
    if method in ("bomf", "bof-p"):
        width = cfg.soft if method == "bomf" else cfg.soft_p
        out["effective"] = {"histograms": True, "assignment": "soft" if width > 0 else "hard",
                            "soft_width": width, "levels": cfg.levels,
                            "k": ({"k_m": cfg.k_m, "k_a": cfg.k_a, "total": 3 * cfg.k_m + 3 * cfg.k_a}
                                  if method == "bomf" else {"k_p": cfg.k_p, "total": cfg.k_p}),
                            "refine": method == "bomf" and cfg.refine,
                            "refine_top": cfg.refine_top if method == "bomf" and cfg.refine else 0,
                            "expand": cfg.expand if method == "bomf" and cfg.refine else 0}
    else:
        out["effective"] = {"histograms": False, "dp": "subsequence DTW, steps (1,1) (1,2) (2,1)",
                            "min_match_share": cfg.min_match_share}
    return out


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
    def build(self, sequences: list[MarkerSequence], progress=None,
              features: list[tuple[np.ndarray, np.ndarray]] | None = None) -> "MotionIndex":
        """Features, normalisation, codebooks and window histograms of `sequences`.
        `features`, when given, are each sequence's (features, valid) already computed (an
        evaluation's cache, the persistent index's content-hashed files)."""
        t0 = time.perf_counter()
        self.recs_ = []
        for k, s in enumerate(sequences):
            f, v = features[k] if features is not None else self.features(s)
            self.recs_.append(_Rec(s, f, v))
            if progress is not None:
                progress(k + 1, len(sequences))
        t1 = time.perf_counter()
        self.fit_model([r.feat for r in self.recs_])
        self.add_recordings([r.feat for r in self.recs_], [r.valid for r in self.recs_],
                            sequences[0].rate_hz if sequences else 30.0)
        for k, r in enumerate(self.recs_):
            o, n = self.rec_offset_[k], self.rec_len_[k]
            r.dp_feat = self.dp_all_[o:o + n]
        t2 = time.perf_counter()
        self.timings_s = {"features": t1 - t0, "index": t2 - t1, "total": t2 - t0}
        return self

    def fit_model(self, feats: list[np.ndarray], threads: int = 1) -> None:
        """What is learnt from the data, unlabelled: the DP normalisation and the codebooks."""
        allf = np.concatenate(feats)

        def stats() -> tuple[np.ndarray, np.ndarray]:
            return np.nanmean(allf, axis=0), np.nanstd(allf, axis=0) + 1e-6

        with ThreadPoolExecutor(max_workers=1) as pool:     # beside the codebooks when threads > 1
            moments = pool.submit(stats) if threads > 1 else None
            if self.method in ("bomf", "bof-p"):
                dim = feats[0].shape[1]
                soft = self.cfg.soft if self.method == "bomf" else self.cfg.soft_p
                self.bag_ = BagOfFeatures(self._factors(dim), levels=self.cfg.levels, seed=self.cfg.seed, soft=soft)
                self.bag_.fit(allf, threads)
            self.mean_, self.std_ = moments.result() if moments is not None else stats()

    def set_model(self, mean: np.ndarray, std: np.ndarray, bag: BagOfFeatures | None) -> None:
        """A model fitted before (a persistent index's): new recordings are indexed with it."""
        self.mean_, self.std_, self.bag_ = mean, std, bag

    def recording_arrays(self, feat: np.ndarray, valid: np.ndarray, rate_hz: float) -> dict:
        """One recording's share of the index under the current model: its DP features and,
        for the histogram methods, its window histograms (rows, uint8) and their (start, stop)."""
        out = {"dp": self._dp_features(feat).astype(np.float32), "valid": np.asarray(valid, bool)}
        if self.method in ("bomf", "bof-p"):
            rows, spans = window_histograms(self.bag_, feat, valid, rate_hz, self.cfg)
            out["rows"], out["spans"] = rows, spans
        return out

    def add_recordings(self, feats, valids, rate_hz: float) -> None:
        """Index recordings under the current model (they follow any indexed already)."""
        parts = [self.recording_arrays(f, v, rate_hz) for f, v in zip(feats, valids)]
        self.set_arrays(parts, rate_hz, append=hasattr(self, "rec_len_"))

    def set_arrays(self, parts: list[dict], rate_hz: float, append: bool = False) -> None:
        first = 0 if not append else len(self.rec_len_)
        lens = np.array([len(p["dp"]) for p in parts], dtype=np.int64)
        dp = [p["dp"] for p in parts]
        valid = [p["valid"] for p in parts]
        if append:
            lens = np.concatenate([self.rec_len_, lens])
            dp, valid = [self.dp_all_] + dp, [self.valid_all_] + valid
        self.rate_hz_ = float(rate_hz)
        self.rec_len_ = lens
        self.rec_offset_ = np.concatenate([[0], np.cumsum(lens)[:-1]]).astype(np.int64)
        self.dp_all_ = np.ascontiguousarray(np.concatenate(dp)) if dp else np.zeros((0, 1), np.float32)
        self.valid_all_ = np.concatenate(valid) if valid else np.zeros(0, bool)
        self.n_frames_ = int(lens.sum())
        if self.method in ("bomf", "bof-p"):
            rows = [p["rows"] for p in parts]
            meta = [np.column_stack([np.full(len(p["spans"]), first + k), p["spans"]]) for k, p in enumerate(parts)]
            if append:
                rows, meta = [self.rows_] + rows, [self.meta_] + meta
            width = (2 ** (self.cfg.levels + 1) - 1) * self.bag_.n_bins
            self.rows_ = np.concatenate(rows) if rows else np.zeros((0, width), np.uint8)
            self.meta_ = np.concatenate(meta).astype(np.int64) if meta else np.zeros((0, 3), np.int64)

    def load_arrays(self, arrays: dict, rate_hz: float) -> "MotionIndex":
        """Query-time state from arrays stored before (a persistent index, memory-mapped):
        dp (N, d), valid (N,), rec_offset, rec_len, and for the histogram methods rows, meta."""
        self.rate_hz_ = float(rate_hz)
        self.dp_all_, self.valid_all_ = arrays["dp"], arrays["valid"]
        self.rec_offset_, self.rec_len_ = np.asarray(arrays["rec_offset"]), np.asarray(arrays["rec_len"])
        self.n_frames_ = int(self.rec_len_.sum())
        if self.method in ("bomf", "bof-p"):
            self.rows_, self.meta_ = arrays["rows"], arrays["meta"]
        return self

    @property
    def n_recordings(self) -> int:
        return len(self.rec_len_)

    def _factors(self, dim: int) -> list[Factor]:
        if self.method == "bof-p":
            return [Factor("p", 0, dim, self.cfg.k_p)]
        sl = self.feature_cfg.factor_slices()
        return ([Factor(n, sl[n].start, sl[n].stop, self.cfg.k_m) for n in M_FACTORS]
                + [Factor(n, sl[n].start, sl[n].stop, self.cfg.k_a) for n in A_FACTORS])

    # ---- query ---------------------------------------------------------------------------
    def query_features(self, seq: MarkerSequence, start: int, stop: int) -> np.ndarray:
        """Features of a span, computed over the whole capture so the wavelets see context.
        A copy: a view would keep the whole capture's features alive as long as the query's
        (21 queries held 42 MB more in the index-scaling bench's query process)."""
        f, _ = self.features(seq)
        return f[start:stop].copy()

    def query(self, qfeat: np.ndarray, allowed: np.ndarray | None = None, top: int | None = None,
              exclude: tuple[int, int, int] | None = None) -> list[Span]:
        """Ranked spans for a query's features; `allowed` masks recordings (leave-one-out);
        `exclude` = (recording, start, stop) is the query's own span, never returned (nor any
        window that overlaps it as much as two spans that suppression would call one)."""
        return self.query_examples([qfeat], allowed, top, [] if exclude is None else [exclude])

    def query_examples(self, qfeats: list[np.ndarray], allowed: np.ndarray | None = None,
                       top: int | None = None, excludes=()) -> list[Span]:
        """Several reference clips of one motion (a lab's examples, beyond the thesis) as one
        query: the histogram methods rank windows by the clips' mean eq. 3.9 score, and bomf's
        refinement orders the refined spans by their mean DP cost (the fusion `expand` uses),
        the boundaries fitted to the first clip; the DP methods average the clips' costs at
        every end frame (`fused_match_regions`). `excludes` are the clips' own spans. With one
        clip this is `query`."""
        if not qfeats:
            raise ValueError("a query needs at least one clip")
        n = self.n_recordings
        allowed = np.ones(n, bool) if allowed is None else np.asarray(allowed, bool)
        excludes = list(excludes)
        if self.method in ("bomf", "bof-p"):
            # with `top`, only the spans that can reach it are made: the refined head and `top`
            # more (a margin for what the exclusion drops after refinement)
            need = None if not top else top + EXCLUDE_MARGIN + (self.cfg.refine_top if self.cfg.refine else 0)
            spans = self._query_windows(qfeats, allowed, excludes, need)
        else:
            spans = self._query_dp(qfeats, allowed, excludes)
        for ex in excludes:
            spans = [s for s in spans if not _same_motion(s, ex, self.cfg.max_overlap)]
        return spans[:top] if top else spans

    def _query_windows(self, qfeats, allowed, excludes, need: int | None = None) -> list[Span]:
        cfg = self.cfg
        scores = self._window_scores(qfeats[0])
        for q in qfeats[1:]:
            scores += self._window_scores(q)
        if len(qfeats) > 1:
            scores /= len(qfeats)
        if not allowed.all():               # else meta's pages are not read (a mapped index)
            scores[~allowed[self.meta_[:, 0]]] = -np.inf
        for ex in excludes:
            scores[_overlapping(self.meta_, ex, cfg.max_overlap)] = -np.inf
        cap = self.cfg.max_candidates
        cost = np.negative(scores, out=scores)      # in place: no second array over every window
        if cap and len(cost) > cap:     # only the best windows can survive suppression anyway
            top = np.argpartition(cost, cap)[:cap]
            order = top[np.argsort(cost[top], kind="stable")]
        else:
            order = np.argsort(cost, kind="stable")
        scores = np.negative(cost, out=cost)        # negation is exact: the scores as they were
        order = order[np.isfinite(scores[order])]
        meta = self._meta_rows(order)          # the candidates' (recording, start, stop), in order
        keep = _suppress(np.arange(len(order)), meta, self.n_recordings, cfg.max_overlap, limit=need)
        spans = [Span(int(meta[j, 0]), int(meta[j, 1]), int(meta[j, 2]), float(scores[order[j]])) for j in keep]
        if self.method == "bomf" and cfg.refine:
            spans = self._refine(qfeats, spans)
        return spans

    def _window_scores(self, qfeat) -> np.ndarray:
        """Every stored window's eq. 3.9 score. With `row_release_` set (a memory-mapped index
        larger than its resident budget), the rows are scored `row_chunk_` at a time, each chunk
        copied into one reused buffer by `row_read_` (or its pages handed back by `row_release_`),
        so the rows never sit in memory all at once."""
        release = getattr(self, "row_release_", None)
        if release is None:
            return window_scores(self.bag_, qfeat, self.rows_, self.cfg.levels)
        q = quantise_rows(query_pyramid(self.bag_, qfeat, self.cfg.levels)[None])[0]
        read = getattr(self, "row_read_", None)     # a copy into one buffer (no page faults)
        n, step = len(self.rows_), self.row_chunk_
        out = np.empty(n)
        for a in range(0, n, step):
            b = min(n, a + step)
            chunk = read(a, b) if read is not None else self.rows_[a:b]
            out[a:b] = intersection_scores_quantised(q, chunk, self.cfg.levels, self.bag_.n_bins)
            if read is None:
                release(a, b)
        return out

    def _meta_rows(self, order: np.ndarray) -> np.ndarray:
        """meta_[order]; a persistent index reads those rows with `meta_take_` (a copy)."""
        take = getattr(self, "meta_take_", None)
        return take(order) if take is not None else self.meta_[order]

    def _frame_ranges(self, starts: np.ndarray, lengths: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """DP features and valid masks of frames [start, start + length) of every range, back to
        back; a persistent index reads them with `dp_ranges_` / `valid_ranges_` (copies)."""
        read_dp, read_valid = getattr(self, "dp_ranges_", None), getattr(self, "valid_ranges_", None)
        if read_dp is not None:
            return read_dp(starts, lengths), read_valid(starts, lengths)
        pick = np.concatenate([np.arange(a, a + n) for a, n in zip(starts, lengths)])
        return self.dp_all_[pick], self.valid_all_[pick]

    def _refine_regions(self, q, rows: np.ndarray, margin: int, min_len: int) -> np.ndarray:
        """refine_spans on just the frames each row's DP may use (its window and `margin`), as
        ranges of their own: the same frames, the same costs bit for bit, and a query reads
        those frames, not the whole DP array. -> (k, 3) start, stop, cost in recording frames."""
        rec, start, stop = rows[:, 0], rows[:, 1], rows[:, 2]
        a = np.maximum(0, start - margin)
        lengths = np.minimum(self.rec_len_[rec], stop + margin) - a
        dp, valid = self._frame_ranges(self.rec_offset_[rec] + a, lengths)
        offsets = np.concatenate([[0], np.cumsum(lengths)[:-1]]).astype(np.int64)
        local = np.column_stack([np.arange(len(rows)), start - a, stop - a]).astype(np.int64)
        res = refine_spans(q, dp, valid, offsets, lengths.astype(np.int64), local, margin, min_len,
                           self.cfg.refine_min_inside)
        res[:, :2] += a[:, None]
        return res

    def _refine(self, qfeats, spans: list[Span]) -> list[Span]:
        """Coarse-to-fine (3.4.2): the histograms limit the search to the best `refine_top`
        windows; DP matching then fits each one's boundaries and, with `rerank`, its cost
        orders them (Match Web's similarity, inside the region the histograms found). Several
        clips: each one's cost, averaged; the boundaries are the first clip's."""
        if not spans:
            return spans
        head = spans[:self.cfg.refine_top]
        rows = np.array([(s.recording, s.start, s.stop) for s in head], dtype=np.int64)
        margin = int(round(self.cfg.refine_margin_s * self.rate_hz_))
        fits = [self._dp_match(np.ascontiguousarray(self._dp_features(q).astype(np.float32)), rows, margin)
                for q in qfeats]
        res = fits[0]
        cost = res[:, 2] if len(fits) == 1 else _mean_costs([f[:, 2] for f in fits])
        refined = [Span(s.recording, int(a), int(b), s.score if not self.cfg.rerank else -float(c))
                   for s, (a, b), c in zip(head, res[:, :2], cost)]
        if self.cfg.rerank:
            order = np.argsort([-x.score for x in refined], kind="stable")
            refined = [refined[i] for i in order]
            meta = np.array([(x.recording, x.start, x.stop) for x in refined], dtype=np.int64)
            keep = _suppress(np.arange(len(refined)), meta, self.n_recordings, self.cfg.max_overlap)
            refined = [refined[i] for i in keep]
            if self.cfg.expand:
                refined = self._expand(refined)
            floor = min((x.score for x in refined if np.isfinite(x.score)), default=0.0)
            tail = [Span(s.recording, s.start, s.stop, floor - 1.0 - k) for k, s in
                    enumerate(spans[self.cfg.refine_top:])]
            return refined + tail
        return refined + spans[self.cfg.refine_top:]

    def _dp_match(self, q: np.ndarray, rows: np.ndarray, margin: int) -> np.ndarray:
        """DP features `q` matched inside each (recording, start, stop) row -> (start, stop, cost)."""
        min_len = max(2, int(self.cfg.min_match_share * len(q)))
        return self._refine_regions(q, rows, margin, min_len)

    def _expand(self, refined: list[Span]) -> list[Span]:
        """Pseudo-relevance feedback (beyond the thesis): the `expand` best refined spans, other
        people's performances of what the query most likely is, each DP-match the refined
        spans too; the mean of all the costs orders them. A query by one person then ranks a
        second person's style of the gesture higher."""
        rows = np.array([(s.recording, s.start, s.stop) for s in refined], dtype=np.int64)
        margin = int(round(self.cfg.expand_margin_s * self.rate_hz_))
        costs = [np.array([-s.score for s in refined])]
        for s in refined[:self.cfg.expand]:
            q, _ = self._frame_ranges(np.array([self.rec_offset_[s.recording] + s.start]), np.array([s.stop - s.start]))
            costs.append(self._dp_match(np.ascontiguousarray(q), rows, margin)[:, 2])
        fused = _mean_costs(costs)
        order = np.argsort(fused, kind="stable")
        return [Span(refined[i].recording, refined[i].start, refined[i].stop, -float(fused[i])) for i in order]

    def _query_dp(self, qfeats, allowed, excludes) -> list[Span]:
        qs = [np.ascontiguousarray(self._dp_features(q).astype(np.float32)) for q in qfeats]
        min_len = max(2, int(self.cfg.min_match_share * len(qs[0])))
        rows = []
        for k in range(self.n_recordings):
            if not allowed[k]:
                continue
            o, n = self.rec_offset_[k], self.rec_len_[k]
            reg = fused_match_regions(qs, self.dp_all_[o:o + n], self.valid_all_[o:o + n], min_len)
            if len(reg):
                rows.append(np.column_stack([np.full(len(reg), k), reg]))
        if not rows:
            return []
        allr = np.concatenate(rows)
        meta = allr[:, :3].astype(np.int64)
        for ex in excludes:
            allr[_overlapping(meta, ex, self.cfg.max_overlap), 3] = np.inf
        order = np.argsort(allr[:, 3], kind="stable")
        order = order[np.isfinite(allr[order, 3])]
        keep = _suppress(order, meta, self.n_recordings, self.cfg.max_overlap)
        return [Span(int(meta[i, 0]), int(meta[i, 1]), int(meta[i, 2]), -float(allr[i, 3])) for i in keep]


def _mean_costs(costs: list[np.ndarray]) -> np.ndarray:
    """The mean of several DP costs of the same spans, over the finite ones (inf: none fits)."""
    c = np.vstack(costs)
    finite = np.isfinite(c)
    n = finite.sum(axis=0)
    total = np.where(finite, c, 0.0).sum(axis=0)
    return np.where(n > 0, total / np.maximum(n, 1), np.inf)


def window_histograms(bag: BagOfFeatures, feat: np.ndarray, valid: np.ndarray, rate_hz: float,
                      cfg: RetrievalConfig) -> tuple[np.ndarray, np.ndarray]:
    """Every window of `cfg.window_s` every `cfg.shift_s` (4.1.1) with enough tracked frames:
    (rows (n, cells x bins) uint8, spans (n, 2) start, stop). Histogram shares are stored as
    255ths: a quarter of the memory of float32, the ranking unchanged to the third decimal,
    and eq. 3.9 divides by the query's own total, so the common scale cancels."""
    shift = max(1, int(round(cfg.shift_s * rate_hz)))
    lengths = [int(round(w * rate_hz)) for w in cfg.window_s]
    cum = cumulative_weights(bag.weights(feat))
    valid_cum = np.concatenate([[0], np.cumsum(valid)])
    rows, spans = [], []
    for length in lengths:
        starts = np.arange(0, len(feat) - length + 1, shift)
        if len(starts) == 0:
            continue
        stops = starts + length
        keep = (valid_cum[stops] - valid_cum[starts]) >= cfg.min_valid_share * length
        starts, stops = starts[keep], stops[keep]
        rows.append(quantise_rows(pyramid_histograms(cum, starts, stops, cfg.levels)))
        spans.append(np.stack([starts, stops], axis=1))
    width = (2 ** (cfg.levels + 1) - 1) * bag.n_bins
    if not rows:
        return np.zeros((0, width), np.uint8), np.zeros((0, 2), np.int64)
    return np.concatenate(rows), np.concatenate(spans).astype(np.int64)


ROW_SCALE = 255.0


def quantise_rows(rows: np.ndarray) -> np.ndarray:
    return np.round(np.clip(rows, 0.0, 1.0) * ROW_SCALE).astype(np.uint8)


def query_pyramid(bag: BagOfFeatures, qfeat: np.ndarray, levels: int) -> np.ndarray:
    """The query's whole span as one temporal pyramid (float shares)."""
    cum = cumulative_weights(bag.weights(qfeat))
    return pyramid_histograms(cum, np.array([0]), np.array([len(qfeat)]), levels)[0]


def window_scores(bag: BagOfFeatures, qfeat: np.ndarray, rows: np.ndarray, levels: int) -> np.ndarray:
    """Eq. 3.9 between the query (its whole span as one pyramid) and every stored window."""
    q = query_pyramid(bag, qfeat, levels)
    return intersection_scores_quantised(quantise_rows(q[None])[0], rows, levels, bag.n_bins)


def _overlapping(meta: np.ndarray, exclude: tuple[int, int, int], max_overlap: float) -> np.ndarray:
    """Rows of (recording, start, stop) that are the same motion as the excluded span."""
    r, a, b = exclude
    inter = np.minimum(meta[:, 2], b) - np.maximum(meta[:, 1], a)
    shorter = np.minimum(meta[:, 2] - meta[:, 1], b - a)
    return (meta[:, 0] == r) & (inter > 0) & (inter >= max_overlap * shorter)


def _same_motion(s: Span, exclude: tuple[int, int, int], max_overlap: float) -> bool:
    return bool(_overlapping(np.array([[s.recording, s.start, s.stop]]), exclude, max_overlap)[0])


@numba.njit(cache=True, nogil=True)
def _suppress_kernel(order, meta, n_recs, max_overlap, limit):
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
            if n_keep == limit:     # greedy and in order: the first `limit` kept are final
                break
    return keep[:n_keep]


def _suppress(order, meta, n_recs, max_overlap, limit: int | None = None) -> np.ndarray:
    """Greedy non-maximum suppression: a span overlapping a better one by `max_overlap` of the
    shorter of the two is the same motion and is dropped. With `limit`, it stops once that
    many are kept (the head of the full result: a kept span is never dropped later)."""
    return _suppress_kernel(np.asarray(order, np.int64), meta, n_recs, float(max_overlap),
                            -1 if limit is None else int(limit))
