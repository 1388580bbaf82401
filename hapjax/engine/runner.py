"""Trustworthy chunked runs: atomic chunk files, a manifest, resume, provenance.

Generic: a run is a resolved config (a JSON-able dict whose hash names the run) and a number of
chunks; `compute(i)` returns chunk `i` as a dict of NumPy arrays. No JAX model, no plotting.

Layout of a run folder `DIR`:

- `DIR/config.yaml` — the resolved config (what the hash covers), written before any chunk.
- `DIR/.chunks/chunk_{i:06d}.npy` — chunk `i`, one structured NumPy array (one field per output),
  written to a temporary file and moved into place with `os.replace`, so a chunk file is either
  absent or complete.
- `DIR/.chunks/manifest.json` — `{"format", "config_hash", "n_chunks", "chunk_size", "done"}`,
  rewritten atomically after each chunk. With several JAX processes each one writes
  `manifest.p{k}.json` for the chunks it owns and the done set is their union.
- `DIR/provenance.json` — seed, versions, git commit, devices, wall time. Kept apart so that the
  result files are byte-identical across runs, chunk sizes and device counts.

Resume: a rerun with the same config skips the chunks the manifest lists (a chunk file that was
moved into place just before a `kill -9` but is not yet listed is simply computed again and
replaced by identical bytes), so no chunk is ever counted twice. A different config in the same
folder is refused (`HapjaxError`, exit 2) unless `overwrite`.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from hapjax.errors import HapjaxError

FORMAT = "hapjax-chunks/1"
CHUNK_DIR = ".chunks"
MANIFEST = "manifest.json"
CONFIG_FILE = "config.yaml"
PROVENANCE_FILE = "provenance.json"
#: What `overwrite` may delete in a run folder (never anything else).
#: design.csv and indices*.csv: a global sensitivity study's sample matrix and indices
#: (hapjax.studies.sensitivity).
OWNED = (CHUNK_DIR, CONFIG_FILE, PROVENANCE_FILE, "results.csv", "trials", "design.csv",
         "indices.csv", "indices_s2.csv")


# ----------------------------------------------------------------------------- atomic files

@contextlib.contextmanager
def atomic_file(path: str | Path, mode: str = "wb"):
    """The one atomic write of hapjax: a file handle on a temporary file beside `path`, flushed,
    fsynced and moved onto `path` with `os.replace` when the block ends; removed if it raises.

    A reader (or a run killed midway) sees the old file or the whole new one, never a part.

    Args:
      path: the final file.
      mode: 'wb' (bytes) or 'w' (text, UTF-8, no newline translation).
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.chmod(tmp, 0o666 & ~_umask())
        kw = {} if "b" in mode else {"encoding": "utf-8", "newline": ""}
        with os.fdopen(fd, mode, **kw) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    """Write `data` to `path` atomically (`atomic_file`)."""
    with atomic_file(path, "wb") as f:
        f.write(data)


def check_out_folder(path, flag: str = "--out") -> Path:
    """Refuse, writing nothing, an output folder that cannot be created or written.

    Accepts an existing writable folder, or a path whose nearest existing parent is a writable
    folder (`mkdir(parents=True)` will make the rest).

    Raises:
      HapjaxError: the path is empty, names an existing file, lies under a file, or the folder
        (or the parent it would be created in) is not writable.
    """
    text = str(path)
    if not text.strip():
        raise HapjaxError(f"{flag} is empty: give an output folder")
    p = Path(path)
    if p.exists():
        if not p.is_dir():
            raise HapjaxError(f"{flag} {text!r} exists and is not a folder")
        if not os.access(p, os.W_OK | os.X_OK):
            raise HapjaxError(f"{flag} {text!r} is not writable")
        return p
    for parent in p.absolute().parents:
        if parent.exists() or parent.is_symlink():
            if not parent.is_dir():
                raise HapjaxError(f"{flag} {text!r} cannot be created: {str(parent)!r} is not a folder")
            if not os.access(parent, os.W_OK | os.X_OK):
                raise HapjaxError(f"{flag} {text!r} cannot be created: {str(parent)!r} is not writable")
            break
    return p


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write_text(path: str | Path, text: str) -> None:
    atomic_write_bytes(path, text.encode("utf-8"))


def csv_text(header, rows, field=str) -> str:
    """CSV text (\n line ends) of a header and rows, each cell written by `field`."""
    import csv
    import io

    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for r in rows:
        w.writerow([field(x) for x in r])
    return buf.getvalue()


def config_hash(config: dict) -> str:
    """sha256 of the canonical JSON of `config` (sorted keys; lists keep their order)."""
    blob = json.dumps(config, sort_keys=True, separators=(",", ":"), ensure_ascii=True)
    return hashlib.sha256(blob.encode()).hexdigest()


def dump_yaml(config: dict) -> str:
    import yaml

    return yaml.safe_dump(config, sort_keys=False, allow_unicode=True, default_flow_style=None,
                          width=100)


# ----------------------------------------------------------------------------- output folders

#: The record a command leaves in the folder it writes: which command, and the hash of its
#: settings (`claim_folder`). Chunked runs (sweep, study) are recognised by their manifest instead.
RUN_RECORD = ".hapjax-run.json"


def file_sha256(path) -> str | None:
    """sha256 of a file's bytes, or None when `path` is None or names no file (a built-in name)."""
    if path is None or not Path(str(path)).is_file():
        return None
    return hashlib.sha256(Path(str(path)).read_bytes()).hexdigest()


def claim_folder(out, command: str, config: dict, owned, force: bool = False, flag: str = "--out",
                 adopt: bool = False, dry: bool = False) -> str:
    """Take `out` for a run of `command` with `config`, the same way for every command.

    * absent or empty, or holding a run of the same command and config: taken ('new' / 'same';
      with `force` the earlier run's files are removed first, 'replaced');
    * holding another run of this command (other settings, or the files of a run from before
      this record existed): refused with one line, unless `force`, which removes every `owned`
      name and the record ('replaced'). Files the command does not own are never deleted;
    * holding another command's run (its record, or a sweep's config.yaml and .chunks/):
      refused, with or without `force`.

    The record `RUN_RECORD` is written (atomically) before anything else, so a folder cut short
    by an interrupt is still recognised.

    Args:
      out: the folder.
      command: the command's name ('explore', 'confusion', ...).
      config: the settings that make two runs the same (JSON-able).
      owned: the names (files or folders directly under `out`) this command writes.
      force: replace another run.
      adopt: take a folder of `owned` files without a record as this command's (bench: its
        suite.csv grows run by run, and predates the record).
      dry: check only, writing and removing nothing (a command that computes before it writes
        checks first, and claims once the computation has succeeded).

    Returns:
      'new', 'same' or 'replaced'.

    Raises:
      HapjaxError: the folder cannot be written, or holds another run and `force` is False.
    """
    p = check_out_folder(out, flag)
    h = config_hash({"command": command, "config": config})
    record = p / RUN_RECORD
    state = "new"
    if p.exists():
        old = None
        if record.exists():
            try:
                old = json.loads(record.read_text())
            except (OSError, ValueError):
                old = {}
        mine = [n for n in owned if (p / n).exists() or (p / n).is_symlink()]
        other = (old.get("command") if old and old.get("command") != command
                 else "sweep` or `hapjax study" if old is None and ((p / CHUNK_DIR).is_dir() or (p / CONFIG_FILE).exists())
                 else None)
        if other:       # another command's run: its files are not ours to replace, even with --force
            raise HapjaxError(f"{flag} {str(out)!r} holds a `hapjax {other}` run; use another {flag}")
        same = (old is not None and old.get("hash") == h) or (old is None and adopt)
        if same and not force:
            state = "same" if old is not None else "new"
        elif old is not None or mine:
            what = "a `hapjax {}` run of other settings".format(command) if old else \
                f"files of an earlier run ({', '.join(sorted(mine)[:3])})"
            if not force:
                raise HapjaxError(f"{flag} {str(out)!r} holds {what}; use another {flag}, or --force to replace it")
            if dry:
                return "replaced"
            for n in owned:
                q = p / n
                if q.is_dir() and not q.is_symlink():
                    shutil.rmtree(q)
                elif q.exists() or q.is_symlink():
                    q.unlink()
            state = "replaced"
    if dry:
        return state
    p.mkdir(parents=True, exist_ok=True)
    if state != "same":
        atomic_write_text(record, json.dumps({"command": command, "hash": h, "config": config},
                                             indent=1, sort_keys=True, default=str) + "\n")
    return state


# ----------------------------------------------------------------------------- chunk arrays

def pack(arrays: dict[str, np.ndarray]) -> np.ndarray:
    """Pack same-length arrays (n, ...) into one structured array (n,) — one field each."""
    names = list(arrays)
    n = {len(a) for a in arrays.values()}
    if len(n) != 1:
        raise ValueError(f"chunk arrays differ in length: { {k: len(v) for k, v in arrays.items()} }")
    dtype = [(k, np.asarray(v).dtype, np.asarray(v).shape[1:]) for k, v in arrays.items()]
    out = np.empty(n.pop(), dtype=dtype)
    for k in names:
        out[k] = arrays[k]
    return out


def unpack(rec: np.ndarray) -> dict[str, np.ndarray]:
    return {k: np.ascontiguousarray(rec[k]) for k in rec.dtype.names}


# ----------------------------------------------------------------------------- processes

from hapjax.engine.processes import barrier, process_info  # noqa: E402,F401 - re-exported

# ----------------------------------------------------------------------------- the run folder

@dataclass
class ChunkStore:
    """One run folder: its resolved config, its chunk files and manifest(s).

    Attributes:
      out: the run folder.
      config: resolved config; its hash identifies the run (chunk size is not part of it).
      n_chunks: number of chunks (0 for a folder that only holds sub-runs).
      chunk_size: items per chunk, recorded so that a resume uses the same chunk boundaries.
      process_index, process_count: this JAX process and how many there are.
    """

    out: Path
    config: dict
    n_chunks: int
    chunk_size: int = 0
    process_index: int = 0
    process_count: int = 1
    hash: str = field(init=False)

    def __post_init__(self):
        self.out = Path(self.out)
        self.hash = config_hash(self.config)

    # -- paths
    @property
    def chunk_dir(self) -> Path:
        return self.out / CHUNK_DIR

    def chunk_path(self, i: int) -> Path:
        return self.chunk_dir / f"chunk_{i:06d}.npy"

    @property
    def manifest_path(self) -> Path:
        name = MANIFEST if self.process_count == 1 else f"manifest.p{self.process_index}.json"
        return self.chunk_dir / name

    def _manifests(self) -> list[dict]:
        if not self.chunk_dir.is_dir():
            return []
        docs = []
        for p in sorted(self.chunk_dir.glob("manifest*.json")):
            try:
                docs.append(json.loads(p.read_text()))
            except (OSError, ValueError):
                raise HapjaxError(f"{p}: unreadable manifest; rerun with --force to start afresh") from None
        return docs

    # -- checks (no writes)
    def check(self, overwrite: bool = False) -> str:
        """Decide what to do with the folder, writing nothing.

        Returns:
          'new' (absent or empty folder), 'resume' (same config), or 'overwrite'.

        Raises:
          HapjaxError: the folder holds another run (or foreign files) and `overwrite` is False,
            or an unfinished run with a different chunk size.
        """
        check_out_folder(self.out)
        if not self.out.exists() or not any(self.out.iterdir()):
            return "new"
        record = self.out / RUN_RECORD
        if record.exists():     # another command's folder (explore, confusion, ...): never mixed
            try:
                other = json.loads(record.read_text()).get("command", "other")
            except (OSError, ValueError):
                other = "other"
            raise HapjaxError(f"--out {str(self.out)!r} holds a `hapjax {other}` run; use another --out")
        if overwrite:
            return "overwrite"
        docs = self._manifests()
        if not docs:
            # A start cut short before its manifest, or a run whose chunks were deleted: safe to
            # (re)start only if everything there is ours and of this very config.
            cfg = self.out / CONFIG_FILE
            ours = all(p.name in OWNED or p.suffix == ".png"
                       or (p.name.startswith(".") and p.name.endswith(".tmp"))
                       for p in self.out.iterdir())
            if ours and (not cfg.exists() or cfg.read_text() == dump_yaml(self.config)):
                return "overwrite"
            raise HapjaxError(f"--out {str(self.out)!r} exists, is not empty and holds no hapjax run "
                              f"(no {CHUNK_DIR}/{MANIFEST}); choose another folder or pass --force")
        old = {d.get("config_hash") for d in docs}
        if old != {self.hash}:
            raise HapjaxError(f"--out {str(self.out)!r} holds a run of a different config "
                              f"(hash {sorted(old)[0][:12]}, this command {self.hash[:12]}; see its "
                              f"{CONFIG_FILE}); use another --out, or --force to replace it")
        done = self._done_from(docs)
        sizes = {d.get("chunk_size") for d in docs}
        if len(done) < self.n_chunks and sizes != {self.chunk_size}:
            raise HapjaxError(f"--out {str(self.out)!r} holds an unfinished run with --chunk "
                              f"{sorted(sizes)[0]}; rerun with --chunk {sorted(sizes)[0]} to resume, "
                              "or --force to start afresh")
        return "resume"

    @staticmethod
    def _done_from(docs) -> set[int]:
        done: set[int] = set()
        for d in docs:
            done.update(int(i) for i in d.get("done", []))
        return done

    # -- writes
    def prepare(self, overwrite: bool = False) -> set[int]:
        """Create or reopen the folder; returns the set of chunks already done (all processes).

        With several processes: every process has checked the folder (`check`, no writes) when
        it reaches the first barrier; process 0 alone then clears (overwrite), creates the
        folder, removes stale temporary files and writes the config; after a second barrier
        every process reads the done set and writes its own manifest.
        """
        multi = self.process_count > 1
        barrier(f"hapjax-checked-{self.hash[:12]}", self.process_count)
        self._ran: set[int] = set()
        if self.process_index == 0:
            state = self.check(overwrite)
            if state == "overwrite":
                self.clear()
            try:
                self.chunk_dir.mkdir(parents=True, exist_ok=True)
            except OSError as e:
                raise HapjaxError(f"--out {str(self.out)!r}: cannot create {str(self.chunk_dir)!r} "
                                  f"({e.strerror or e})") from None
            self.remove_temps()
            self._done = self._done_from(self._manifests()) if state == "resume" else set()
            self._mine = {i for i in self._done if self.mine(i)}
            self._write_manifest()          # first, so that the folder is recognised as a run
            cfg = self.out / CONFIG_FILE
            text = dump_yaml(self.config)
            if not cfg.exists() or cfg.read_text() != text:
                atomic_write_text(cfg, text)
        barrier(f"hapjax-prepared-{self.hash[:12]}", self.process_count)
        if multi and self.process_index != 0:
            self._done = self._done_from(self._manifests())
            self._mine = {i for i in self._done if self.mine(i)}
            self._write_manifest()
        return set(self._done)

    def remove_temps(self) -> None:
        """Delete temporary files a killed run left behind (their final files were never made).

        Called by process 0 only while no other process writes (between the prepare barriers)."""
        for d in (self.out, self.chunk_dir, self.out / "trials"):
            if d.is_dir():
                for p in d.glob(".*.tmp"):
                    p.unlink(missing_ok=True)

    def clear(self) -> None:
        """Remove what a run writes (OWNED names, plots, sub-run folders with a manifest)."""
        for name in OWNED:
            p = self.out / name
            if p.is_dir():
                shutil.rmtree(p)
            elif p.exists():
                p.unlink()
        for p in self.out.glob("*.png"):
            p.unlink()
        for p in self.out.iterdir():
            if p.is_dir() and (p / CHUNK_DIR).is_dir():
                shutil.rmtree(p)

    def _write_manifest(self) -> None:
        doc = {"format": FORMAT, "config_hash": self.hash, "n_chunks": self.n_chunks,
               "chunk_size": self.chunk_size, "done": sorted(self._mine),
               "process": [self.process_index, self.process_count],
               "ran": sorted(getattr(self, "_ran", ()))}
        atomic_write_text(self.manifest_path, json.dumps(doc, indent=1) + "\n")

    def save(self, i: int, arrays: dict[str, np.ndarray]) -> None:
        """Write chunk `i` atomically, then record it in the manifest (atomically too)."""
        rec = pack(arrays)
        import io

        buf = io.BytesIO()
        np.save(buf, rec, allow_pickle=False)
        atomic_write_bytes(self.chunk_path(i), buf.getvalue())
        self._done.add(i)
        self._mine.add(i)
        self._ran.add(i)
        self._write_manifest()

    def load(self, i: int) -> dict[str, np.ndarray]:
        return unpack(np.load(self.chunk_path(i), allow_pickle=False))

    def mine(self, i: int) -> bool:
        """Chunk `i` belongs to this process (round robin over JAX processes)."""
        return i % self.process_count == self.process_index

    def pending(self) -> list[int]:
        return [i for i in range(self.n_chunks) if self.mine(i) and i not in self._done]

    def sync(self) -> set[int]:
        """After every process ran its chunks: wait for them (a barrier) and reread the done set."""
        barrier(f"hapjax-ran-{self.hash[:12]}", self.process_count)
        docs = self._manifests()
        self._done = self._done_from(docs)
        missing = sorted(set(range(self.n_chunks)) - self._done)
        if missing:
            raise HapjaxError(f"{self.out}: chunks {missing[:5]} are missing after the run")
        return set(self._done)

    def chunks_per_process(self) -> list[int]:
        """How many chunks each process of this run computed (not those found done), by index."""
        counts = [0] * self.process_count
        for d in self._manifests():
            k, pc = d.get("process", [0, 1])
            if pc == self.process_count and 0 <= k < pc:
                counts[k] = len(d.get("ran", []))
        return counts


def run_chunks(store: ChunkStore, compute: Callable[[int], dict], sizes: Callable[[int], int],
               progress: bool = True, desc: str | None = None) -> None:
    """Compute and save every pending chunk of this process, with a tqdm bar on stderr.

    Args:
      store: a prepared ChunkStore.
      compute: chunk index -> dict of arrays (its items).
      sizes: chunk index -> number of items (for the bar's trial count and ETA).
      progress: show the bar (off for --quiet).
      desc: label of the bar.
    """
    from tqdm import tqdm

    mine = [i for i in range(store.n_chunks) if store.mine(i)]
    todo = store.pending()
    total = sum(sizes(i) for i in mine)
    done = total - sum(sizes(i) for i in todo)
    with tqdm(total=total, initial=done, unit="trial", desc=desc, disable=not progress,
              file=sys.stderr, dynamic_ncols=True, smoothing=0.1) as bar:
        for i in todo:
            arrays = compute(i)
            try:
                store.save(i, arrays)
            except OSError as e:
                kept = len(store._done)
                raise HapjaxError(
                    f"cannot write chunk {i} to {store.chunk_dir} ({e.strerror or e}); the {kept} "
                    "finished chunks are kept: fix that and rerun the same command to resume") from None
            bar.update(sizes(i))


# ----------------------------------------------------------------------------- provenance

def git_commit(path: str | Path | None = None) -> str | None:
    """`git rev-parse HEAD` of the folder holding hapjax (None without git or outside a repo)."""
    here = Path(path) if path else Path(__file__).resolve().parent
    try:
        r = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True,
                           timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    return r.stdout.strip() if r.returncode == 0 and r.stdout.strip() else None


#: The CPU's vector extensions that XLA:CPU compiles for: a run's bits are those of its host's
#: instruction set (a near-tie of the score can fall the other way on another: docs/fit.md).
ISA_FLAGS = ("avx512f", "avx2", "avx", "fma", "sse4_2", "asimd", "sve")


def cpu_info(cpuinfo: str | Path = "/proc/cpuinfo") -> str:
    """The host CPU's model and the vector extensions of ISA_FLAGS it has, e.g.
    'AMD EPYC (avx2, avx, fma, sse4_2)' (from `cpuinfo`; else `platform.processor()`)."""
    import platform

    model, flags = "", set()
    try:
        for line in Path(cpuinfo).read_text().splitlines():
            key, _, val = line.partition(":")
            key = key.strip().lower()
            if key in ("model name", "cpu model") and not model:
                model = val.strip()
            elif key in ("flags", "features") and not flags:
                flags = set(val.split())
    except OSError:
        pass
    model = model or platform.processor() or platform.machine() or "unknown"
    have = [f for f in ISA_FLAGS if f in flags]
    return f"{model} ({', '.join(have)})" if have else model


def provenance(config_hash_: str, seed: int | None, wall_s: float, extra: dict | None = None) -> dict:
    """Versions, commit, devices and timing of a run (everything that may differ between runs)."""
    import platform

    import hapjax

    doc = {"hapjax": hapjax.__version__, "python": platform.python_version(),
           "numpy": np.__version__, "git_commit": git_commit(), "seed": seed,
           "config_hash": config_hash_, "wall_time_s": round(float(wall_s), 3),
           "finished_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
           "argv": list(sys.argv), "cpu": cpu_info()}
    try:
        import jax
        import jaxlib

        doc.update(jax=jax.__version__, jaxlib=jaxlib.__version__,
                   backend=jax.default_backend(), local_devices=jax.local_device_count(),
                   devices=jax.device_count(), process_index=jax.process_index(),
                   process_count=jax.process_count())
    except Exception:  # pragma: no cover
        pass
    doc.update(extra or {})
    return doc


def write_provenance(out: str | Path, doc: dict) -> None:
    atomic_write_text(Path(out) / PROVENANCE_FILE, json.dumps(doc, indent=1, sort_keys=True) + "\n")
