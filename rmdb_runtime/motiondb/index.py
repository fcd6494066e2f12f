"""The persistent retrieval index: features, model and window histograms built once, stored as
plain .npy arrays with a small JSON manifest, and memory-mapped by every query.

Layout of an index directory:

  manifest.json           version, method, retrieval and feature configuration, the
                          recordings (file, sha256, first frame, frames, labels), array files
  mean.npy std.npy        the DP normalisation (the model, with the codebooks)
  codebook_<n>.npy sigma.npy   the Bag-of-features codebooks and soft widths (histogram methods)
  dp.G.npy valid.G.npy    every recording's DP features back to back, generation G
  rows.G.npy meta.G.npy   window histograms (uint8 255ths) and their (recording, start, stop)
  features/               file-level features keyed by the file's content hash (a cache: an
                          unchanged file is never re-extracted, whichever index it goes into)

The model (normalisation and codebooks) is fitted on the data of the first build, or taken
from another index (`model_from`); `add` indexes new files with the stored model, so adding a
file gives the same arrays as building from all the files with that model. A query loads
nothing but the manifest and the model: the arrays are memory-mapped, and what a query reads of
them (window rows chunk by chunk, its candidates' meta, the DP frames of the spans it refines)
is copied out of the page cache by pread, so its resident memory is those copies, not the maps.
"""

from __future__ import annotations

import hashlib
import json
import mmap
import os
import time
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import numpy as np

from ..atomic import atomic_open, atomic_write_text, output_directory
from ..errors import MocapError, RmdbError
from ..motion.classify.bag_of_features import BagOfFeatures, Factor, in_threads
from ..motion.classify.features import FeatureConfig
from ..motion.classify.retrieval import METHODS, MotionIndex, RetrievalConfig, describe
from ..motion.classify.wavelet import fft_workers
from ..motion.mocap.load import LoadOptions, load_capture, parse_source

INDEX_VERSION = 1
MANIFEST = "manifest.json"
FEATURE_CACHE = "features"
DAMAGED = "the file is truncated or corrupt; rebuild the index with `rmdb db index`"
_GLOBS = {"bvh": ("*.bvh",), "c3d": ("*.c3d",), "kinect": ("*.csv",), "msrc12": ("*.csv",)}
_HASH_CHUNK_BYTES = 1 << 20
RESIDENT_ROWS_MB = 16.0      # window rows above this are scored in chunks whose pages are let go
ROW_CHUNK_MB = 8.0
META_CHUNK_MB = 1.0          # window meta is read in chunks of this (only those holding a candidate)


@dataclass(frozen=True)
class CaptureFile:
    path: Path
    fmt: str             # as loaded: bvh, c3d, kinect (msrc12 files load as kinect, with tags)
    tagged: bool         # msrc12: read the tagstream beside it


def capture_files(data: str) -> list[CaptureFile]:
    """FORMAT:DIR or FORMAT:FILE -> the capture files in name order."""
    fmt, path = parse_source(data)
    if path.is_dir():
        files = sorted(f for g in _GLOBS[fmt] for f in path.glob(g))
    elif path.is_file():
        files = [path]
    else:
        raise RmdbError(f"--data {data}: no such file or directory")
    return [CaptureFile(f.resolve(), "kinect" if fmt == "msrc12" else fmt, fmt == "msrc12") for f in files]


def content_hash(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        while chunk := fh.read(_HASH_CHUNK_BYTES):
            h.update(chunk)
    return h.hexdigest()


def _feature_key(kind: str, fmt: str, opts: LoadOptions, feature_cfg: FeatureConfig) -> str:
    """What besides the bytes decides a file's features: a change of any of it is a miss."""
    text = json.dumps([kind, fmt, asdict(opts), asdict(feature_cfg)], sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def extract_file(cf: CaptureFile, method: str, feature_cfg: FeatureConfig, cache_dir: Path | None,
                 opts: LoadOptions = LoadOptions(), fft_threads: int = -1, by_file: bool = False) -> dict:
    """One file -> its features (from the content-hash cache when there), valid mask and
    metadata; {"skipped": reason} when it cannot be read. Runs in a worker process. With
    `by_file` and a cache, the arrays stay in the cache file and "cached" names it (a worker
    then sends back a path, not the arrays)."""
    with fft_workers(fft_threads):
        return _extract_file(cf, method, feature_cfg, cache_dir, opts, by_file)


def _extract_file(cf: CaptureFile, method: str, feature_cfg: FeatureConfig, cache_dir: Path | None,
                  opts: LoadOptions, by_file: bool) -> dict:
    cpu0 = time.process_time()
    try:
        sha = content_hash(cf.path)
        gesture, tags = None, []
        if cf.tagged:
            tag_path = next((p for p in cf.path.parent.glob(cf.path.stem + ".*")
                             if p.suffix.lower() == ".tagstream"), None)
            from ..motion.classify.evaluation import load_msrc12_file   # build only: not a query's 6 MB

            rec = load_msrc12_file(cf.path, tag_path, opts)
            seq, gesture, tags = rec.seq, rec.gesture, [int(t) for t in rec.tags]
        else:
            seq = load_capture(cf.path, cf.fmt, opts)
    except (MocapError, OSError) as exc:
        return {"file": str(cf.path), "skipped": str(exc)}
    probe = MotionIndex(method, feature_cfg=feature_cfg)
    kind = "f" if method in ("bomf", "matchweb-f") else "p"
    key = f"{sha}_{_feature_key(kind, cf.fmt, opts, feature_cfg)}"
    hit = False
    cached = cache_dir / f"{key}.npz" if cache_dir is not None else None
    if cached is not None and cached.is_file():
        try:
            with np.load(cached, allow_pickle=False) as z:
                feat, valid = z["feat"], z["valid"]
            hit = feat.shape[0] == valid.shape[0] == seq.n_frames
        except (OSError, ValueError, KeyError):
            hit = False
    if not hit:
        feat, valid = probe.features(seq)
        if cached is not None:         # one file per capture: one fsync, not two
            with atomic_open(cached, "wb") as fh:
                np.savez(fh, feat=feat, valid=valid)
    arrays = {"cached": str(cached)} if by_file and cached is not None else {"feat": feat, "valid": valid}
    return {"file": str(cf.path), "fmt": cf.fmt, "sha256": sha, "frames": int(seq.n_frames),
            "rate_hz": float(seq.rate_hz), "skeleton": seq.skeleton, "gesture": gesture, "tags": tags,
            **arrays, "cache_hit": hit, "cpu_s": time.process_time() - cpu0}


def _read_cached(e: dict) -> dict:
    """A worker's result whose arrays it left in the cache file: read them (from the page cache,
    cheaper than pickling some 1 kB per frame through a pipe)."""
    if "cached" in e:
        path = e.pop("cached")
        try:
            with np.load(path, allow_pickle=False) as z:
                e["feat"], e["valid"] = z["feat"], z["valid"]
        except (OSError, ValueError, KeyError) as exc:
            raise RmdbError(f"{path}: the feature cache entry just written cannot be read ({exc})") from None
    return e


def extract_all(files: list[CaptureFile], method: str, feature_cfg: FeatureConfig, cache_dir: Path | None,
                jobs: int, opts: LoadOptions = LoadOptions()) -> list[dict]:
    """extract_file over many files, spread over `jobs` worker processes (joblib, in order)."""
    if jobs <= 1 or len(files) <= 1:
        return [extract_file(cf, method, feature_cfg, cache_dir, opts) for cf in files]
    from joblib import Parallel, delayed

    # the biggest files first, so no worker is left with a long one at the end
    order = sorted(range(len(files)), key=lambda k: -files[k].path.stat().st_size)
    done = Parallel(n_jobs=jobs, backend="loky")(
        delayed(extract_file)(files[k], method, feature_cfg, cache_dir, opts, 1, True) for k in order)
    out = [None] * len(files)
    for k, e in zip(order, done):
        out[k] = _read_cached(e)
    return out


# ---- writing -------------------------------------------------------------------------------------
def _save(directory: Path, name: str, arr: np.ndarray) -> None:
    with atomic_open(directory / name, "wb") as fh:
        np.save(fh, np.ascontiguousarray(arr))


def _save_model(directory: Path, idx: MotionIndex) -> dict:
    _save(directory, "mean.npy", idx.mean_)
    _save(directory, "std.npy", idx.std_)
    model = {"mean": "mean.npy", "std": "std.npy"}
    if idx.bag_ is not None:
        for n, cb in enumerate(idx.bag_.codebooks_):
            _save(directory, f"codebook_{n}.npy", cb)
        _save(directory, "sigma.npy", idx.bag_.sigma_)
        model["bag"] = {"factors": [[f.name, f.start, f.stop, f.k] for f in idx.bag_.factors],
                        "levels": idx.bag_.levels, "seed": idx.bag_.seed, "soft": idx.bag_.soft,
                        "codebooks": [f"codebook_{n}.npy" for n in range(len(idx.bag_.codebooks_))],
                        "sigma": "sigma.npy"}
    return model


def _write_arrays(directory: Path, generation: int, arrays: dict) -> dict:
    names = {}
    for key, arr in arrays.items():
        name = f"{key}.{generation}.npy"
        _save(directory, name, arr)
        names[key] = name
    return names


def _manifest(method, cfg, feature_cfg, rate_hz, recordings, model, arrays, generation, stats) -> dict:
    return {"version": INDEX_VERSION, "method": method, "config": describe(method, cfg, feature_cfg),
            "retrieval_config": {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(cfg).items()},
            "feature_config": asdict(feature_cfg), "rate_hz": rate_hz, "recordings": recordings,
            "model": model, "arrays": arrays, "generation": generation, "stats": stats}


def _recording_row(e: dict, offset: int) -> dict:
    return {k: e[k] for k in ("file", "fmt", "sha256", "frames", "skeleton", "gesture", "tags")} | {"offset": offset}


def build_index(data: str | list[str], out: str | Path, method: str = "bomf", cfg: RetrievalConfig = RetrievalConfig(),
                feature_cfg: FeatureConfig = FeatureConfig(), jobs: int | None = None,
                model_from: str | Path | None = None, cache_dir: str | Path | None = None) -> dict:
    """Build an index of every capture in `data` (one FORMAT:DIR/FILE or several) into `out`."""
    if method not in METHODS:
        raise RmdbError(f"--method: unknown {method!r}; one of {', '.join(METHODS)}")
    out = output_directory(out)
    cache = Path(cache_dir) if cache_dir else out / FEATURE_CACHE
    jobs = jobs or os.cpu_count() or 1
    t0, cpu0 = time.perf_counter(), time.process_time()
    files = [cf for d in ([data] if isinstance(data, str) else data) for cf in capture_files(d)]
    extracted = extract_all(files, method, feature_cfg, cache, jobs)
    skipped = [{"file": e["file"], "reason": e["skipped"]} for e in extracted if "skipped" in e]
    good = [e for e in extracted if "skipped" not in e]
    if not good:
        raise RmdbError(f"--data {data}: no readable capture" + (f" ({skipped[0]['reason']})" if skipped else ""))
    rates = {e["rate_hz"] for e in good}
    if len(rates) != 1:
        raise RmdbError(f"--data {data}: captures at several rates {sorted(rates)}")
    t1 = time.perf_counter()
    idx = MotionIndex(method, cfg, feature_cfg)
    if model_from is not None:
        src = open_index(model_from)
        if src.method != method:
            raise RmdbError(f"--model-from {model_from}: an index of {src.method}, not {method}")
        idx = MotionIndex(method, src.cfg, src.feature_cfg)
        idx.set_model(src.index.mean_, src.index.std_, src.index.bag_)
        cfg, feature_cfg = src.cfg, src.feature_cfg
    else:
        idx.bag_ = None
        idx.fit_model([e["feat"] for e in good], threads=jobs)
    parts = in_threads(lambda e: idx.recording_arrays(e["feat"], e["valid"], e["rate_hz"]), good, jobs)
    idx.set_arrays(parts, rates.pop())
    t2 = time.perf_counter()
    model = _save_model(out, idx)
    arrays = _write_arrays(out, 1, _index_arrays(idx))
    frames = int(idx.n_frames_)
    stats = {"frames": frames, "hours": frames / idx.rate_hz_ / 3600.0, "jobs": jobs,
             "features_s": t1 - t0, "index_s": t2 - t1, "write_s": time.perf_counter() - t2,
             "total_s": time.perf_counter() - t0, "cache_hits": sum(e["cache_hit"] for e in good),
             # CPU seconds: this process plus the extraction in the workers (not their start-up)
             "cpu_s": time.process_time() - cpu0 + (sum(e["cpu_s"] for e in good) if jobs > 1 else 0.0)}
    stats["frames_per_s"] = frames / stats["total_s"]
    offsets = idx.rec_offset_
    recs = [_recording_row(e, int(o)) for e, o in zip(good, offsets)]
    manifest = _manifest(method, cfg, feature_cfg, idx.rate_hz_, recs, model, arrays, 1, stats)
    atomic_write_text(out / MANIFEST, json.dumps(manifest, indent=1))
    _remove_stale(out, arrays)
    return {"out": str(out), "method": method, "recordings": len(recs), "skipped": skipped,
            **stats, "bytes": index_bytes(out)}


def _index_arrays(idx: MotionIndex) -> dict:
    arrays = {"dp": idx.dp_all_, "valid": idx.valid_all_, "rec_offset": idx.rec_offset_, "rec_len": idx.rec_len_}
    if idx.method in ("bomf", "bof-p"):
        arrays["rows"], arrays["meta"] = idx.rows_, idx.meta_
    return arrays


def _remove_stale(directory: Path, arrays: dict) -> None:
    """Array files of older generations, once the manifest no longer names them."""
    live = set(arrays.values())
    for p in directory.glob("*.*.npy"):
        if p.name not in live and p.name.split(".")[0] in ("dp", "valid", "rec_offset", "rec_len", "rows", "meta"):
            p.unlink(missing_ok=True)


def add_to_index(index_dir: str | Path, data: str, jobs: int | None = None, cache_dir: str | Path | None = None) -> dict:
    """Index the captures in `data` with the stored model and append them; files already in
    the index (same content hash) are skipped and listed. The old arrays stay until the new
    manifest names the new ones, so an interrupted add leaves the index as it was."""
    t0 = time.perf_counter()
    index_dir = Path(index_dir)
    pi = open_index(index_dir)
    jobs = jobs or os.cpu_count() or 1
    cache = Path(cache_dir) if cache_dir else index_dir / FEATURE_CACHE
    files = capture_files(data)
    extracted = extract_all(files, pi.method, pi.feature_cfg, cache, jobs)
    skipped = [{"file": e["file"], "reason": e["skipped"]} for e in extracted if "skipped" in e]
    known = {r["sha256"] for r in pi.recordings}
    new = []
    for e in extracted:
        if "skipped" in e:
            continue
        if e["sha256"] in known:
            skipped.append({"file": e["file"], "reason": "already in the index (same content)"})
            continue
        if e["rate_hz"] != pi.rate_hz:
            skipped.append({"file": e["file"], "reason": f"rate {e['rate_hz']} Hz, the index is {pi.rate_hz} Hz"})
            continue
        known.add(e["sha256"])
        new.append(e)
    if not new:
        return {"index": str(index_dir), "added": 0, "skipped": skipped, "recordings": len(pi.recordings)}
    idx = MotionIndex(pi.method, pi.cfg, pi.feature_cfg)
    idx.set_model(pi.index.mean_, pi.index.std_, pi.index.bag_)
    old = {k: np.asarray(v) for k, v in _index_arrays(pi.index).items()}
    idx.load_arrays(old, pi.rate_hz)
    arrays_of = idx.recording_arrays
    idx.set_arrays(in_threads(lambda e: arrays_of(e["feat"], e["valid"], e["rate_hz"]), new, jobs),
                   pi.rate_hz, append=True)
    generation = pi.manifest["generation"] + 1
    arrays = _write_arrays(index_dir, generation, _index_arrays(idx))
    first = len(pi.recordings)
    recs = pi.recordings + [_recording_row(e, int(idx.rec_offset_[first + k])) for k, e in enumerate(new)]
    stats = dict(pi.manifest["stats"])
    stats.update(frames=int(idx.n_frames_), hours=idx.n_frames_ / pi.rate_hz / 3600.0,
                 last_add_s=time.perf_counter() - t0, last_add_frames=int(sum(e["frames"] for e in new)))
    manifest = dict(pi.manifest, recordings=recs, arrays=arrays, generation=generation, stats=stats)
    del pi, old, idx
    atomic_write_text(index_dir / MANIFEST, json.dumps(manifest, indent=1))
    _remove_stale(index_dir, arrays)
    return {"index": str(index_dir), "added": len(new), "skipped": skipped, "recordings": len(recs),
            "frames": stats["frames"], "add_s": stats["last_add_s"], "bytes": index_bytes(index_dir)}


def index_bytes(directory: str | Path) -> dict:
    """On disk: what a query maps (arrays, model, manifest) and the feature cache beside it."""
    directory = Path(directory)
    query = sum(p.stat().st_size for p in directory.iterdir() if p.is_file())
    cache_dir = directory / FEATURE_CACHE
    cache = sum(p.stat().st_size for p in cache_dir.iterdir()) if cache_dir.is_dir() else 0
    return {"query_arrays": query, "feature_cache": cache}


# ---- reading -------------------------------------------------------------------------------------
class PersistentIndex:
    """An index directory opened for queries: the model in memory, the arrays memory-mapped."""

    def __init__(self, directory: Path, manifest: dict, index: MotionIndex, mapped=()):
        self.directory = directory
        self.maps = [a.base for a in mapped if isinstance(getattr(a, "base", None), mmap.mmap)]
        self.manifest = manifest
        self.index = index
        self.method = manifest["method"]
        self.cfg = index.cfg
        self.feature_cfg = index.feature_cfg
        self.rate_hz = float(manifest["rate_hz"])
        self.recordings = manifest["recordings"]

    def query(self, qfeat: np.ndarray, top: int | None = None, allowed=None, exclude=None):
        try:
            return self.index.query(qfeat, allowed, top=top, exclude=exclude)
        finally:
            self.release_pages()

    def release_pages(self) -> None:
        """The mapped pages a query touched leave this process; they stay in the page cache.
        A query reads by copy, so these are what `allowed` and `exclude` read of the window
        meta (its whole recording column) and small rows scanned in place: a query process
        holds one query's pages, not the union over every query it answered."""
        for mm in self.maps:
            mm.madvise(mmap.MADV_DONTNEED)

    def sources(self) -> list[str]:
        return [r["file"] for r in self.recordings]


def check_index_covers(pi: PersistentIndex, sources: list[str]) -> PersistentIndex:
    """The index must hold exactly `sources`, in that order, as bomf (a build's search)."""
    if pi.method != "bomf":
        raise RmdbError(f"{pi.directory}: an index of {pi.method}; the build searches with bomf")
    have = [str(Path(f).resolve()) for f in pi.sources()]
    want = [str(Path(f).resolve()) for f in sources]
    if have != want:
        extra = sorted(set(have) - set(want))
        lacking = sorted(set(want) - set(have))
        raise RmdbError(f"{pi.directory}: the index does not hold exactly the build's captures "
                        f"(missing {lacking[:3]}, extra {extra[:3]}" + (", order differs" if not extra and not lacking else "")
                        + "); rebuild it with `rmdb db index` over the build's capture directories")
    return pi


class _ArrayFile:
    """A read-only C-ordered .npy (1-D or 2-D) read by pread: what a query reads this way is
    copied out of the page cache and never mapped, so it does not count in the process's
    resident memory once the copy is dropped. (Faulting pages of a mapping in maps a whole
    page-cache folio each: at 7.7 h, refining 200 spans through the map touched 29 MB.)"""

    def __init__(self, path: Path):
        with open(path, "rb") as fh:
            version = np.lib.format.read_magic(fh)
            read = np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
            shape, fortran, dtype = read(fh)
            self.offset = fh.tell()
        if fortran or len(shape) not in (1, 2):
            raise RmdbError(f"{path}: expected a C-ordered 1-D or 2-D array, got shape {shape}")
        self.shape, self.dtype = tuple(shape), np.dtype(dtype)
        self.row_bytes = int(np.prod(shape[1:], dtype=np.int64)) * self.dtype.itemsize
        self._close = os.close          # still callable while the interpreter tears `os` down
        self.path, self.fd = path, os.open(path, os.O_RDONLY)

    def __del__(self) -> None:
        if getattr(self, "fd", None) is not None:
            self._close(self.fd)

    def _pread(self, out: np.ndarray, a: int, b: int) -> None:
        """Rows [a, b) into `out` (a C-contiguous array of exactly those rows)."""
        view, done, n = memoryview(out.reshape(-1).view(np.uint8)), 0, (b - a) * self.row_bytes
        while done < n:
            got = os.preadv(self.fd, [view[done:]], self.offset + a * self.row_bytes + done)
            if got <= 0:
                raise RmdbError(f"{self.path}: rows {a}..{b} end early (file truncated?)")
            done += got

    def ranges(self, starts: np.ndarray, lengths: np.ndarray) -> np.ndarray:
        """Rows [start, start + length) of every range, back to back, in one new array."""
        out = np.empty((int(np.sum(lengths)),) + self.shape[1:], self.dtype)
        at = 0
        for a, n in zip(starts.tolist(), lengths.tolist()):
            self._pread(out[at:at + n], a, a + n)
            at += n
        return out

    def take(self, indices: np.ndarray, chunk_rows: int) -> np.ndarray:
        """Rows at `indices` (any order): the file read in chunks of `chunk_rows`, only the
        chunks holding one of them, and those rows picked out."""
        out = np.empty((len(indices),) + self.shape[1:], self.dtype)
        if len(indices) == 0:
            return out
        by_row = np.argsort(indices, kind="stable")
        sorted_rows = indices[by_row]
        buf = np.empty((chunk_rows,) + self.shape[1:], self.dtype)
        lo = 0
        while lo < len(sorted_rows):
            a = int(sorted_rows[lo])
            b = min(self.shape[0], a + chunk_rows)
            hi = int(np.searchsorted(sorted_rows, b))
            self._pread(buf[:b - a], a, b)
            out[by_row[lo:hi]] = buf[sorted_rows[lo:hi] - a]
            lo = hi
        return out


class _MappedRows(_ArrayFile):
    """The window rows: mapped (the array the index holds) and read in chunks by pread into
    one reused buffer; `release` hands a chunk's mapped pages back (madvise DONTNEED: the
    file's pages stay in the page cache, they leave this process)."""

    def __init__(self, path: Path):
        super().__init__(path)
        if len(self.shape) != 2:
            raise RmdbError(f"{path}: expected a C-ordered 2-D array, got shape {self.shape}")
        with open(path, "rb") as fh:
            self.mm = mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ)
        self.array = np.frombuffer(self.mm, dtype=self.dtype, count=int(np.prod(self.shape)),
                                   offset=self.offset).reshape(self.shape)
        self.buffer = None

    def read(self, a: int, b: int) -> np.ndarray:
        """Rows [a, b) copied from the page cache into one reused buffer. Scanning the map
        page-faults every page back in after DONTNEED, which cost as much as the scoring;
        a copy does not, and the process still holds one chunk however large the index."""
        n = (b - a) * self.row_bytes
        if self.buffer is None or self.buffer.nbytes < n:
            self.buffer = np.empty(n, np.uint8)
        out = self.buffer[:n].view(self.dtype).reshape(b - a, self.shape[1])
        self._pread(out, a, b)
        return out

    def release(self, a: int, b: int) -> None:
        start = self.offset + a * self.row_bytes
        stop = self.offset + b * self.row_bytes
        start -= start % mmap.PAGESIZE
        if stop > start:
            self.mm.madvise(mmap.MADV_DONTNEED, start, stop - start)


def _need(manifest: dict, key: str, path: Path, kind=None):
    if key not in manifest:
        raise RmdbError(f"{path}: key {key!r} missing")
    value = manifest[key]
    if kind is not None and not isinstance(value, kind):
        raise RmdbError(f"{path}: key {key!r}: expected {kind.__name__}, got {type(value).__name__}")
    return value


def _config_from(manifest_cfg: dict, cls, path: Path, key: str):
    names = {f.name for f in fields(cls)}
    unknown = sorted(set(manifest_cfg) - names)
    if unknown:
        raise RmdbError(f"{path}: key {key!r}: unknown fields {unknown}")
    values = {k: (tuple(v) if isinstance(v, list) else v) for k, v in manifest_cfg.items()}
    return cls(**values)


def open_index(directory: str | Path, resident_rows_mb: float = RESIDENT_ROWS_MB) -> PersistentIndex:
    """Read and check a manifest, load the model, memory-map the arrays (read-only). Window
    rows larger than `resident_rows_mb` are scanned in chunks that do not stay resident."""
    directory = Path(directory)
    path = directory / MANIFEST
    if directory.exists() and not directory.is_dir():
        raise RmdbError(f"{directory}: not an index (a file; an index is the directory `rmdb db index --out` "
                        "wrote)")
    try:
        manifest = json.loads(path.read_text())
    except FileNotFoundError:
        raise RmdbError(f"{directory}: not an index (no {MANIFEST}; build one with `rmdb db index`)") from None
    except OSError as exc:
        raise RmdbError(f"{path}: {exc.strerror}") from None
    except json.JSONDecodeError as exc:
        raise RmdbError(f"{path}: line {exc.lineno}: {exc.msg}") from None
    if _need(manifest, "version", path, int) != INDEX_VERSION:
        raise RmdbError(f"{path}: key 'version': {manifest['version']}, this runtime reads {INDEX_VERSION}")
    method = _need(manifest, "method", path, str)
    if method not in METHODS:
        raise RmdbError(f"{path}: key 'method': unknown {method!r}")
    cfg = _config_from(_need(manifest, "retrieval_config", path, dict), RetrievalConfig, path, "retrieval_config")
    feature_cfg = _config_from(_need(manifest, "feature_config", path, dict), FeatureConfig, path, "feature_config")
    rate_hz = float(_need(manifest, "rate_hz", path))
    recs = _need(manifest, "recordings", path, list)
    model = _need(manifest, "model", path, dict)
    names = _need(manifest, "arrays", path, dict)

    def load(name: str, mmap: bool = True) -> np.ndarray:
        f = directory / name
        try:
            return np.load(f, mmap_mode="r" if mmap else None, allow_pickle=False)
        except (OSError, ValueError) as exc:
            raise RmdbError(f"{f}: {exc}: {DAMAGED}") from None

    idx = MotionIndex(method, cfg, feature_cfg)
    bag = None
    if "bag" in model:
        b = model["bag"]
        bag = BagOfFeatures([Factor(str(n), int(a), int(z), int(k)) for n, a, z, k in b["factors"]],
                            levels=int(b["levels"]), seed=int(b["seed"]), soft=float(b["soft"]))
        bag.codebooks_ = [load(n, mmap=False) for n in b["codebooks"]]
        bag.sigma_ = load(b["sigma"], mmap=False)
    idx.set_model(load(model["mean"], mmap=False), load(model["std"], mmap=False), bag)
    needed = ["dp", "valid", "rec_offset", "rec_len"] + (["rows", "meta"] if method in ("bomf", "bof-p") else [])
    missing = [k for k in needed if k not in names]
    if missing:
        raise RmdbError(f"{path}: key 'arrays': missing {missing}")
    arrays = {k: load(names[k]) for k in needed}
    mapped = None
    if "rows" in arrays and arrays["rows"].nbytes > resident_rows_mb * 2 ** 20:
        try:
            mapped = _MappedRows(directory / names["rows"])
        except (OSError, ValueError) as exc:
            raise RmdbError(f"{directory / names['rows']}: {exc}: {DAMAGED}") from None
        arrays["rows"] = mapped.array
    n_frames = int(np.asarray(arrays["rec_len"]).sum())
    if len(arrays["rec_len"]) != len(recs) or arrays["dp"].shape[0] != n_frames or arrays["valid"].shape[0] != n_frames:
        raise RmdbError(f"{path}: arrays and recordings disagree ({len(recs)} recordings, "
                        f"{arrays['dp'].shape[0]} DP frames, {n_frames} frames in rec_len)")
    if "rows" in arrays and (arrays["rows"].dtype != np.uint8 or len(arrays["rows"]) != len(arrays["meta"])):
        raise RmdbError(f"{path}: window rows must be uint8 and as many as their meta rows")
    idx.load_arrays(arrays, rate_hz)
    if mapped is not None:
        idx.row_release_ = mapped.release
        idx.row_read_ = mapped.read
        idx.row_chunk_ = max(1, int(ROW_CHUNK_MB * 2 ** 20 // mapped.row_bytes))
    # what a query reads of the DP features and window meta is copied, not faulted in
    try:
        dp, valid = _ArrayFile(directory / names["dp"]), _ArrayFile(directory / names["valid"])
        idx.dp_ranges_, idx.valid_ranges_ = dp.ranges, valid.ranges
        if "meta" in arrays:
            meta = _ArrayFile(directory / names["meta"])
            chunk = max(1, int(META_CHUNK_MB * 2 ** 20 // meta.row_bytes))
            idx.meta_take_ = lambda rows: meta.take(rows, chunk)
    except OSError as exc:
        raise RmdbError(f"{directory}: {exc}") from None
    # rows stay: small ones are scanned whole by every query, large ones are read in chunks
    return PersistentIndex(directory, manifest, idx, [arrays[k] for k in ("dp", "valid", "meta") if k in arrays])
