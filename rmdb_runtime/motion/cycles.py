"""The repeated cycle of a captured motion (a wave), and playing it another number of times.

Beyond the thesis (Table 3.2: BYEBYE "wave hand several times", no parameter): this project's
gestures take a repetition count, `repeats`. An authored gesture knows its cycle from its
keyframes, a captured one does not: the waves are found here. The motion's
oscillating part (each channel minus its moving mean over the longest period) is projected on
its first principal component; the period is the lag of that signal's autocorrelation peak;
the cycle boundaries are its peaks (the same phase of every wave) spaced about one period
apart, the longest such run. Fewer than MIN_CYCLES waves, or an autocorrelation under
MIN_CORRELATION, is no repeatable section.

Re-tiling joins source frames of the same phase; what two such frames differ by (a human
wave is not exactly periodic) is spread over the frames either side of the seam by a smooth
offset, so no step jumps.
"""

from __future__ import annotations

import numpy as np

MIN_PERIOD_S = 0.25          # a wave faster than 4 Hz is tremor, not a gesture
MAX_PERIOD_S = 2.5           # slower than this is not a repeated wave
MIN_CORRELATION = 0.5        # autocorrelation at the period: under this the motion is not periodic
MIN_CYCLES = 2               # waves needed to call a section repeatable
PERIOD_TOLERANCE = (0.7, 1.4)  # a peak spacing within these shares of the period continues the run
PEAK_SHARE = 0.3             # a boundary peak reaches at least this share of the signal's largest


def _moving_mean(x: np.ndarray, width: int) -> np.ndarray:
    pad = width // 2
    xp = np.pad(x, ((pad, width - 1 - pad), (0, 0)), mode="edge")
    c = np.cumsum(np.vstack([np.zeros((1, x.shape[1])), xp]), axis=0)
    return (c[width:] - c[:-width]) / width


def find_cycle_boundaries(frames: np.ndarray, rate_hz: float) -> np.ndarray | None:
    """Frame indices b_0 < ... < b_n (n >= MIN_CYCLES) at the same phase of consecutive
    waves of `frames` (T, D), or None when the motion has no repeated section."""
    frames = np.asarray(frames, dtype=float)
    lo, hi = int(np.ceil(MIN_PERIOD_S * rate_hz)), int(MAX_PERIOD_S * rate_hz)
    if len(frames) < 2 * lo * (MIN_CYCLES + 1):
        return None
    osc = frames - _moving_mean(frames, min(hi, len(frames)))
    osc -= osc.mean(axis=0)
    _, _, vt = np.linalg.svd(osc, full_matrices=False)
    s = osc @ vt[0]
    energy = float(s @ s)
    if energy <= 1e-12:
        return None
    lags = np.arange(lo, min(hi, len(s) // 2) + 1)
    if len(lags) == 0:
        return None
    corr = np.array([s[:-k] @ s[k:] / np.sqrt((s[:-k] @ s[:-k]) * (s[k:] @ s[k:]) + 1e-18) for k in lags])
    # the first local maximum over the threshold: the period, not a multiple of it
    peaks = [i for i in range(1, len(corr) - 1) if corr[i] >= corr[i - 1] and corr[i] >= corr[i + 1]]
    good = [i for i in peaks if corr[i] >= MIN_CORRELATION]
    if not good:
        return None
    period = int(lags[good[0]])
    if s[np.argmax(np.abs(s))] < 0:
        s = -s                             # boundaries at the larger excursion's peaks
    floor = PEAK_SHARE * float(s.max())
    tops = [t for t in range(1, len(s) - 1) if s[t] >= s[t - 1] and s[t] > s[t + 1] and s[t] >= floor]
    tops = _spaced(tops, s, int(PERIOD_TOLERANCE[0] * period))
    best, run = [], tops[:1]
    for a, b in zip(tops, tops[1:]):
        if PERIOD_TOLERANCE[0] * period <= b - a <= PERIOD_TOLERANCE[1] * period:
            run.append(b)
        else:
            best, run = max(best, run, key=len), [b]
    best = max(best, run, key=len)
    return np.array(best) if len(best) - 1 >= MIN_CYCLES else None


def _spaced(tops: list[int], s: np.ndarray, min_gap: int) -> list[int]:
    """The peaks with the lower of two closer than `min_gap` dropped (a wobble on one wave)."""
    out: list[int] = []
    for t in tops:
        if out and t - out[-1] < min_gap:
            if s[t] > s[out[-1]]:
                out[-1] = t
            continue
        out.append(t)
    return out


def retile(frames: np.ndarray, key_frame: int, bounds: np.ndarray, repeats: int) -> tuple[np.ndarray, int]:
    """`frames` (T, D) with the waves between `bounds` (n = len(bounds) - 1 of them) played
    `repeats` times: what comes before the first wave and after the last is kept; fewer waves
    drop the later ones, more repeat the last. (frames, key frame): the key frame follows its
    source frame, or the seam where that frame was dropped."""
    bounds = [int(b) for b in bounds]
    n = len(bounds) - 1
    if repeats == n or repeats < 1 or n < 1:
        return frames, key_frame
    end = len(frames)
    if repeats < n:
        segments = [(0, bounds[repeats]), (bounds[n], end)]
    else:
        segments = [(0, bounds[n])] + [(bounds[n - 1], bounds[n])] * (repeats - n) + [(bounds[n], end)]
    out = np.concatenate([frames[a:b] for a, b in segments]).astype(float, copy=True)
    half = max(1, int(np.min(np.diff(bounds))) // 2)      # seams' spreads never overlap
    pos, key = 0, None
    for k, (a, b) in enumerate(segments):
        if key is None and a <= key_frame < b:
            key = pos + key_frame - a
        if k and a != segments[k - 1][1]:
            _blend_seam(out, pos, frames[a] - frames[segments[k - 1][1]], half)
            if key is None and segments[k - 1][1] <= key_frame < a:
                key = pos
        pos += b - a
    return out, min(key if key is not None else key_frame, len(out) - 1)


def _blend_seam(out: np.ndarray, seam: int, offset: np.ndarray, half: int) -> None:
    """Spread `offset` (the next frame minus the frame the source would have played) over up
    to `half` frames either side of `seam`, in place: half of it is added before the seam,
    rising smoothly from 0, and half taken off after it, falling smoothly to 0."""
    before, after = min(half, seam), min(half, len(out) - seam)
    if before:
        u = (np.arange(before) + 1.0) / (before + 1)
        out[seam - before:seam] += 0.5 * (u * u * (3 - 2 * u))[:, None] * offset
    if after:
        u = (np.arange(after) + 1.0) / (after + 1)
        out[seam:seam + after] -= 0.5 * (1 - u * u * (3 - 2 * u))[:, None] * offset
