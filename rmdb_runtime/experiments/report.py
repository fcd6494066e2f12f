"""`rmdb report LOG...`: the thesis' chapter-6 measures from interaction logs, per system.

- response time (6.1.2, Fig. 6.2): from the moment the subject finishes speaking to the first
  setpoint of the robot's gesture, split into alpha (the utterance came while the robot was
  still performing: the person interrupted) and beta; the voice's start is reported beside
  it (voice_response_s), from the same moment, and the robot's own share (after_heard_s:
  from the recogniser's hand-over to the first setpoint), and alpha/beta on utterances of
  the same length (the recogniser's latency grows with the length: same_length_ratio);
- subjects, speakers and speaker ratio = speakers / subjects (6.2, Table 6.2, Fig. 6.4);
- residence time (6.2.4, Fig. 6.5): from the moment a speaker starts speaking (their first
  utterance's start) to leaving (or to the end of the log when they never left); a log
  without utterance starts (written before they were logged) counts from the first end;
- interruptions: interactions (any event) that cut the robot's running one short;
  unanswered: utterances whose speaker had left before the robot's turn.

Logs written by `rmdb demo` carry their system (UI+NP, I+NP, UI+P, I+P); a daemon's log is
reported under its file name.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..errors import RmdbError

SYSTEM_ORDER = ("UI+NP", "I+NP", "UI+P", "I+P")
LENGTH_DIGITS = 2      # utterance lengths equal to 10 ms are the same length


def read_log(path: str | Path) -> list[dict]:
    path = Path(path)
    out = []
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except OSError as exc:
        raise RmdbError(f"{path}: cannot read: {exc.strerror or exc}") from None
    for n, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            rec = json.loads(line)
        except json.JSONDecodeError as exc:
            raise RmdbError(f"{path}:{n}: not a JSON line ({exc.msg})") from None
        if not isinstance(rec, dict) or "event" not in rec:
            raise RmdbError(f"{path}:{n}: not an interaction record (no 'event')")
        out.append(rec)
    return out


def _stats(values) -> dict:
    a = np.asarray([v for v in values if v is not None], dtype=float)
    if not a.size:
        return {"n": 0, "mean": None, "median": None, "p95": None, "se": None}
    return {"n": int(a.size), "mean": float(a.mean()), "median": float(np.median(a)),
            "p95": float(np.percentile(a, 95)), "se": float(a.std(ddof=1) / np.sqrt(a.size)) if a.size > 1 else 0.0}


def response_s(rec: dict) -> float | None:
    """Thesis 6.1.2: from the end of the subject's speech to the first setpoint of the
    robot's gesture (None: no gesture started, or not an utterance)."""
    return _since_end(rec, "first_setpoint_s")


def after_heard_s(rec: dict) -> float | None:
    """The robot's own share of the response: from the moment the recogniser handed the
    utterance over to the gesture's first setpoint (None where the log has no heard_s)."""
    if rec.get("event") != "utterance" or rec.get("first_setpoint_s") is None or rec.get("heard_s") is None:
        return None
    return rec["first_setpoint_s"] - rec["heard_s"]


def voice_response_s(rec: dict) -> float | None:
    """From the end of the subject's speech to the start of the robot's voice."""
    return _since_end(rec, "speech_start_s")


def _since_end(rec: dict, key: str) -> float | None:
    if rec.get("event") != "utterance" or rec.get(key) is None or rec.get("utterance_end_s") is None:
        return None
    return rec[key] - rec["utterance_end_s"]


def is_alpha(rec: dict) -> bool:
    """Thesis 6.1.1's alpha: the person spoke while the robot was still performing."""
    return bool(rec.get("overlapped", rec.get("interrupted")))


def speaking_s(rec: dict) -> float | None:
    """How long the subject spoke (None where the log has no start)."""
    if rec.get("utterance_start_s") is None or rec.get("utterance_end_s") is None:
        return None
    return round(rec["utterance_end_s"] - rec["utterance_start_s"], LENGTH_DIGITS)


def same_length_ratio(alpha_r: list[dict], beta_r: list[dict]) -> dict:
    """alpha/beta on utterances of the same length: per length that has both, the alpha and
    the beta mean response, each weighted by the alpha count at that length (so the beta
    side takes the alpha side's mix of lengths). The recogniser's latency grows with the
    utterance, so a plain alpha/beta also compares two mixes of lengths."""
    by_len: dict[float, tuple[list, list]] = {}
    for recs, k in ((alpha_r, 0), (beta_r, 1)):
        for r in recs:
            if (length := speaking_s(r)) is not None and (rs := response_s(r)) is not None:
                by_len.setdefault(length, ([], []))[k].append(rs)
    both = {L: ab for L, ab in by_len.items() if ab[0] and ab[1]}
    a = sum(len(al) * np.mean(al) for al, _ in both.values())
    b = sum(len(al) * np.mean(be) for al, be in both.values())
    return {"ratio": float(a / b) if both and b > 0 else None,
            "alpha_matched": sum(len(al) for al, _ in both.values()),
            "beta_matched": sum(len(be) for _, be in both.values()), "lengths_s": sorted(both)}


def _ratio(alpha, beta) -> float | None:
    a, b = _stats(alpha)["mean"], _stats(beta)["mean"]
    return a / b if a is not None and b else None


def system_report(records: list[dict]) -> dict:
    utt = [r for r in records if r["event"] == "utterance"]
    answered = [r for r in utt if r.get("answered", True)]
    alpha_r = [r for r in answered if is_alpha(r)]
    beta_r = [r for r in answered if not is_alpha(r)]
    alpha, beta = [response_s(r) for r in alpha_r], [response_s(r) for r in beta_r]
    arrive, leave = {}, {}
    for r in records:
        if r["event"] == "presence":
            (arrive if r["action"] == "arrive" else leave).setdefault(r["person"], r["t_s"])
    first_said: dict[str, float] = {}
    for r in sorted((r for r in utt if r.get("speaker")), key=lambda r: r["utterance_end_s"]):
        start = r.get("utterance_start_s")
        first_said.setdefault(r["speaker"], start if start is not None else r["utterance_end_s"])
    subjects = set(arrive) | set(first_said)
    end = max([r.get("utterance_end_s") or 0.0 for r in utt] + [r.get("t_s", 0.0) for r in records
                                                              if r["event"] == "presence"] + [0.0])
    residence = [leave.get(p, end) - t for p, t in first_said.items()]
    return {
        "communications": {"alpha": len(alpha), "beta": len(beta)},
        "response_s": {"alpha": _stats(alpha), "beta": _stats(beta), "all": _stats(alpha + beta)},
        "voice_response_s": {"alpha": _stats(voice_response_s(r) for r in alpha_r),
                             "beta": _stats(voice_response_s(r) for r in beta_r)},
        "after_heard_s": {"alpha": _stats(after_heard_s(r) for r in alpha_r),
                          "beta": _stats(after_heard_s(r) for r in beta_r)},
        "alpha_over_beta": _ratio(alpha, beta),
        "alpha_over_beta_same_length": same_length_ratio(alpha_r, beta_r),
        "interruptions": sum(1 for r in records if r.get("interrupted")),
        "unanswered": len(utt) - len(answered),
        "subjects": len(subjects), "speakers": len(first_said),
        "non_speakers": len(subjects) - len(first_said),
        "speaker_ratio": len(first_said) / len(subjects) if subjects else None,
        "residence_s": _stats(residence),
        "fallbacks": sum(1 for r in utt if r.get("rule") == "fallback"),
    }


def report(paths: list[str], plots_dir: str | None = None) -> dict:
    by_system: dict[str, list[dict]] = {}
    for p in paths:
        for rec in read_log(p):
            by_system.setdefault(rec.get("system") or Path(p).stem, []).append(rec)
    order = sorted(by_system, key=lambda s: (SYSTEM_ORDER.index(s) if s in SYSTEM_ORDER else 99, s))
    out = {"logs": [str(p) for p in paths], "systems": {s: system_report(by_system[s]) for s in order}}
    sys_ = out["systems"]
    if all(s in sys_ for s in SYSTEM_ORDER):
        ratio = {}
        for i, ui in (("I+NP", "UI+NP"), ("I+P", "UI+P")):
            a_i, a_ui = sys_[i]["response_s"]["alpha"]["mean"], sys_[ui]["response_s"]["alpha"]["mean"]
            ratio[f"{i}/{ui}"] = (a_i / a_ui) if a_i is not None and a_ui else None
        out["alpha_response_ratio_interruptible_over_uninterruptible"] = ratio
    if plots_dir:
        out["plots"] = _plots(out, Path(plots_dir))
    return out


def format_table(rep: dict) -> str:
    """One row per system: response (first setpoint) and voice means in ms, alpha/beta."""
    rows = ["system  alpha n  alpha ms  beta n  beta ms  a/b  a/b same length (n a, b)  voice a ms  voice b ms  "
            "heard+ a ms  heard+ b ms  interrupts  unanswered  subjects  speakers  ratio  residence s"]

    def fmt(x, width, scale=1e3, digits=0):
        return f"{x * scale:{width}.{digits}f}" if x is not None else f"{'-':>{width}}"

    for s, r in rep["systems"].items():
        a, b = r["response_s"]["alpha"], r["response_s"]["beta"]
        va, vb = r["voice_response_s"]["alpha"], r["voice_response_s"]["beta"]
        ha, hb = r["after_heard_s"]["alpha"], r["after_heard_s"]["beta"]
        sl = r["alpha_over_beta_same_length"]
        rows.append(f"{s:7s} {a['n']:7d} {fmt(a['mean'], 9)} {b['n']:7d} {fmt(b['mean'], 8)} "
                    f"{fmt(r['alpha_over_beta'], 4, 1, 2)} {fmt(sl['ratio'], 5, 1, 2)} "
                    f"({sl['alpha_matched']:2d}, {sl['beta_matched']:2d}){'':12s} "
                    f"{fmt(va['mean'], 11)} {fmt(vb['mean'], 11)} "
                    f"{fmt(ha['mean'], 12)} {fmt(hb['mean'], 12)} "
                    f"{r['interruptions']:11d} {r['unanswered']:11d} {r['subjects']:9d} {r['speakers']:9d} "
                    f"{fmt(r['speaker_ratio'], 6, 1, 2)} {fmt(r['residence_s']['mean'], 12, 1, 1)}")
    return "\n".join(rows)


def _plots(rep: dict, out: Path) -> list[str]:
    from ..atomic import atomic_open
    from ..extras import pyplot

    plt = pyplot()
    out.mkdir(parents=True, exist_ok=True)
    names = list(rep["systems"])
    files = []
    fig, ax = plt.subplots(figsize=(7, 3.6))
    x = np.arange(len(names))
    for k, kind in enumerate(("alpha", "beta")):
        m = [rep["systems"][s]["response_s"][kind]["mean"] or 0.0 for s in names]
        e = [rep["systems"][s]["response_s"][kind]["se"] or 0.0 for s in names]
        ax.bar(x + (k - 0.5) * 0.38, np.array(m) * 1e3, 0.38, yerr=np.array(e) * 1e3, label=kind, capsize=3)
    ax.set_xticks(x, names)
    ax.set_ylabel("response time [ms]")
    ax.set_title("response time by system (Fig. 6.2): alpha interrupting, beta not")
    ax.legend()
    fig.tight_layout()
    with atomic_open(out / "response_by_system.png", "wb") as fh:
        fig.savefig(fh, format="png", dpi=100)
    plt.close(fig)
    files.append("response_by_system.png")
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(8, 3.4))
    a1.bar(names, [rep["systems"][s]["speaker_ratio"] or 0.0 for s in names])
    a1.set_title("speaker ratio (Fig. 6.4)")
    res = [rep["systems"][s]["residence_s"] for s in names]
    a2.bar(names, [r["mean"] or 0.0 for r in res], yerr=[r["se"] or 0.0 for r in res], capsize=3)
    a2.set_title("residence time [s] (Fig. 6.5)")
    fig.tight_layout()
    with atomic_open(out / "speakers_residence.png", "wb") as fh:
        fig.savefig(fh, format="png", dpi=100)
    plt.close(fig)
    files.append("speakers_residence.png")
    return files
