"""hapjax.engine.runner: atomic chunks, manifest, resume, refusal of a changed config, bounded memory."""

import json
import tracemalloc

import numpy as np
import pytest

from hapjax.engine import runner
from hapjax.engine.runner import ChunkStore
from hapjax.errors import HapjaxError


def _store(tmp_path, cfg=None, n=5, size=3, name="run"):
    return ChunkStore(tmp_path / name, cfg or {"a": 1, "b": [1, 2]}, n_chunks=n, chunk_size=size)


def _chunk(i, n=3):
    return {"x": np.arange(n, dtype=np.float32) + i, "k": np.full((n, 2), i, np.int32),
            "ok": np.arange(n) % 2 == 0}


def test_atomic_write_leaves_no_temp(tmp_path):
    p = tmp_path / "f.txt"
    runner.atomic_write_text(p, "one")
    runner.atomic_write_text(p, "two")
    assert p.read_text() == "two"
    assert [q.name for q in tmp_path.iterdir()] == ["f.txt"]


def test_config_hash_is_canonical():
    assert runner.config_hash({"a": 1, "b": 2}) == runner.config_hash({"b": 2, "a": 1})
    assert runner.config_hash({"a": [1, 2]}) != runner.config_hash({"a": [2, 1]})


def test_pack_roundtrip():
    c = _chunk(4)
    back = runner.unpack(runner.pack(c))
    assert set(back) == set(c)
    for k in c:
        np.testing.assert_array_equal(back[k], c[k])
        assert back[k].dtype == c[k].dtype


def test_prepare_save_resume(tmp_path):
    s = _store(tmp_path)
    assert s.check() == "new"
    assert s.prepare() == set()
    assert (s.out / "config.yaml").exists()
    for i in (0, 2):
        s.save(i, _chunk(i))
    man = json.loads(s.manifest_path.read_text())
    assert man["done"] == [0, 2] and man["config_hash"] == s.hash and man["n_chunks"] == 5
    # a new process with the same config resumes
    s2 = _store(tmp_path)
    assert s2.check() == "resume"
    assert s2.prepare() == {0, 2}
    assert s2.pending() == [1, 3, 4]
    np.testing.assert_array_equal(s2.load(2)["x"], _chunk(2)["x"])
    calls = []

    def compute(i):
        calls.append(i)
        return _chunk(i)

    runner.run_chunks(s2, compute, lambda i: 3, progress=False)
    assert calls == [1, 3, 4]
    assert s2.sync() == set(range(5))
    # nothing left to do: a third run computes nothing
    s3 = _store(tmp_path)
    s3.prepare()
    assert s3.pending() == []
    assert not [p for p in s3.chunk_dir.iterdir() if p.suffix == ".tmp"]


def test_chunk_written_but_not_listed_is_redone_once(tmp_path):
    """kill -9 between the chunk's os.replace and the manifest update: recompute, same file."""
    s = _store(tmp_path)
    s.prepare()
    s.save(0, _chunk(0))
    s.save(1, _chunk(1))
    before = s.chunk_path(1).read_bytes()
    man = json.loads(s.manifest_path.read_text())
    man["done"] = [0]
    s.manifest_path.write_text(json.dumps(man))
    s2 = _store(tmp_path)
    s2.prepare()
    assert s2.pending() == [1, 2, 3, 4]
    s2.save(1, _chunk(1))
    assert s2.chunk_path(1).read_bytes() == before
    assert json.loads(s2.manifest_path.read_text())["done"] == [0, 1]


def test_temp_files_of_a_killed_run_are_removed(tmp_path):
    s = _store(tmp_path)
    s.prepare()
    (s.chunk_dir / ".chunk_000001.npy.abc.tmp").write_bytes(b"half")
    (s.out / "trials").mkdir()
    (s.out / "trials" / ".setting_0000.csv.x.tmp").write_text("half")
    _store(tmp_path).prepare()
    assert not list(s.out.rglob("*.tmp"))


def test_changed_config_is_refused(tmp_path):
    s = _store(tmp_path)
    s.prepare()
    s.save(0, _chunk(0))
    other = _store(tmp_path, cfg={"a": 2, "b": [1, 2]})
    with pytest.raises(HapjaxError, match="different config"):
        other.check()
    with pytest.raises(HapjaxError):
        other.prepare()
    assert json.loads(s.manifest_path.read_text())["config_hash"] == s.hash   # untouched
    assert other.check(overwrite=True) == "overwrite"
    other.prepare(overwrite=True)
    assert other.pending() == list(range(5))
    assert not s.chunk_path(0).exists()


def test_unfinished_run_with_other_chunk_size(tmp_path):
    s = _store(tmp_path)
    s.prepare()
    s.save(0, _chunk(0))
    with pytest.raises(HapjaxError, match="--chunk 3"):
        _store(tmp_path, n=2, size=8).check()
    for i in range(1, 5):
        s.save(i, _chunk(i))
    # a finished run may be re-finalised with any chunk size
    assert _store(tmp_path, n=2, size=8).check() == "resume"


def test_foreign_folder_refused_and_overwrite_keeps_foreign_files(tmp_path):
    d = tmp_path / "run"
    d.mkdir()
    (d / "notes.txt").write_text("mine")
    s = _store(tmp_path)
    with pytest.raises(HapjaxError, match="holds no hapjax run"):
        s.check()
    s.prepare(overwrite=True)
    assert (d / "notes.txt").read_text() == "mine"
    # a start cut short before its manifest (only our own files) is restarted silently
    e = tmp_path / "cut"
    e.mkdir()
    (e / ".chunks").mkdir()
    assert _store(tmp_path, name="cut").check() == "overwrite"


def test_git_commit_tolerates_no_git(tmp_path, monkeypatch):
    assert runner.git_commit(tmp_path) is None
    monkeypatch.setenv("PATH", str(tmp_path))          # no git binary at all
    assert runner.git_commit() is None
    doc = runner.provenance("h", 3, 1.5)
    assert doc["seed"] == 3 and doc["git_commit"] is None and doc["jax"]


def test_process_round_robin(tmp_path):
    # process 0 creates the folder (the others wait at a barrier for it), then process 1
    ChunkStore(tmp_path / "r", {"a": 1}, n_chunks=7, chunk_size=1, process_index=0,
               process_count=3).prepare()
    s = ChunkStore(tmp_path / "r", {"a": 1}, n_chunks=7, chunk_size=1, process_index=1,
                   process_count=3)
    s.prepare()
    assert s.pending() == [1, 4]
    assert s.manifest_path.name == "manifest.p1.json"


# ------------------------------------------------------------------ memory follows the chunk

def _fake_explore_run(tmp_path, trials, chunk, measure=True):
    """A sweep plan run with a cheap NumPy fake kernel; returns the tracemalloc peak (bytes)."""
    from hapjax.studies import sweep

    spec = sweep.make_spec("explore", trials, [("noise", "0,0.5")], outputs=["results", "trials"])
    plan = sweep.plan_sweep(spec, chunk)
    store = ChunkStore(tmp_path / f"n{trials}", plan.config, len(plan.chunks), plan.chunk)
    store.prepare()

    def fake(i):
        n = plan.chunk_size(i)
        rng = np.random.default_rng(i)
        g = rng.random(n, dtype=np.float32) * 10
        return {"l": np.full(n, 10, np.int32), "gamma": g, "gamma_per_l": g / 10,
                "covered": g > 5}

    if measure:
        tracemalloc.start()
    try:
        runner.run_chunks(store, fake, plan.chunk_size, progress=False)
        store.sync()
        sweep.write_outputs(plan, store, store.out)
        _, peak = tracemalloc.get_traced_memory() if measure else (0, 0)
    finally:
        tracemalloc.stop()
    rows = (store.out / "trials" / "setting_0001.csv").read_text().count("\n")
    assert rows == trials + 1
    return peak


def test_memory_follows_chunk_not_trials(tmp_path):
    _fake_explore_run(tmp_path, 10, 500, measure=False)   # imports and caches outside the count
    # tracemalloc counts every thread's allocations (earlier tests may leave JAX or tqdm threads
    # running), so take the quieter of two measurements of each
    small = min(_fake_explore_run(tmp_path / f"s{i}", 2_000, 500) for i in range(2))
    big = min(_fake_explore_run(tmp_path / f"b{i}", 20_000, 500) for i in range(2))  # 10× the trials
    assert big < 1.5 * small + 128_000, (small, big)
    # all per-trial outputs of the big run would be 2 × 20 000 rows; the peak stays far below
    assert big < 1_000_000, big


def test_provenance_names_the_cpu_and_its_vector_extensions(tmp_path):
    """A run's bits are its host's instruction set's: provenance says which (model and the
    ISA_FLAGS the CPU has, read from /proc/cpuinfo where there is one)."""
    doc = runner.provenance("h", 0, 0.1)
    assert doc["cpu"] == runner.cpu_info() and doc["cpu"]
    info = tmp_path / "cpuinfo"
    info.write_text("processor\t: 0\nmodel name\t: Test CPU 9000\nflags\t\t: fpu sse4_2 avx avx2 fma avx512f\n")
    assert runner.cpu_info(info) == "Test CPU 9000 (avx512f, avx2, avx, fma, sse4_2)"
    assert runner.cpu_info(tmp_path / "none") not in ("", None)          # no file: platform's answer
