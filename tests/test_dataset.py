"""Tests of the single-obstacle dataset (``ease_of_reach.blocking.dataset``) and ``ers dataset``.

Tiny grids only (3 x 3 cells, 0.3 m apart: ~0.5 s a sample). The reference dataset is computed once,
in-process and uninterrupted; every other way of computing it (2 worker processes, killed and
resumed, a lost worker and resumed, a Dask LocalCluster) must give identical samples.
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from ease_of_reach.blocking.dataset import (
    DatasetConfig,
    draw_sample,
    finished,
    load_dataset,
    read_manifest,
    read_sample,
    run_dataset,
    sample_path,
)
from ease_of_reach.blocking.training_scene import TARGET
from ease_of_reach.cli import main
from ease_of_reach.errors import ErsError
from ease_of_reach.scene import BoxObstacle, penetration, scene_from_dict

CELLS, SPACING, SEED = 3, 0.3, 0
N = 10  # enough samples for a run of a few seconds on 2 workers, so that it can be killed midway
ERS = Path(sys.executable).parent / "ers"


def config(samples: int = N, **kw) -> DatasetConfig:
    return DatasetConfig(samples=samples, seed=SEED, cells=CELLS, spacing=SPACING, **kw)


def ers_cmd(*args: str) -> list[str]:
    cmd = [str(ERS)] if ERS.exists() else [sys.executable, "-m", "ease_of_reach"]
    return [*cmd, *args]


def dataset_args(out: Path, cache: Path, samples: int = N, *extra: str) -> list[str]:
    return ["dataset", "--samples", str(samples), "--out", str(out), "--cells", str(CELLS),
            "--spacing", str(SPACING), "--seed", str(SEED), "--cache-dir", str(cache), "--no-progress",
            *extra]


def assert_same_samples(got: list[dict], want: list[dict]) -> None:
    """Every field but the timing equal, bit for bit."""
    assert [s["index"] for s in got] == [s["index"] for s in want]
    for a, b in zip(got, want):
        for key in a:
            if key == "seconds":
                continue
            assert np.array_equal(np.asarray(a[key]), np.asarray(b[key])), (a["index"], key)
            assert np.asarray(a[key]).dtype == np.asarray(b[key]).dtype, (a["index"], key)


def sample_files(out: Path) -> list[Path]:
    return sorted((out / "samples").glob("sample-*.npz")) if (out / "samples").is_dir() else []


@pytest.fixture(scope="module")
def cache(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("ers_dataset_cache")


@pytest.fixture(scope="module")
def reference(tmp_path_factory, cache) -> tuple[Path, list[dict]]:
    """The uninterrupted dataset of N samples, in this process (workers=1)."""
    out = tmp_path_factory.mktemp("reference") / "ds"
    summary = run_dataset(out, config(), workers=1, progress=False, cache_dir=str(cache))
    assert summary["computed"] == N and summary["done"] == N
    cfg, samples = load_dataset(out)
    assert cfg == config()
    return out, samples


def one_error_line(stderr: str) -> str:
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert len(lines) == 1, stderr
    assert "Traceback" not in stderr
    assert lines[0].startswith("ers: error: "), lines[0]
    return lines[0]


# ---------------------------------------------------------------------------------------------
# The samples' parameters.
# ---------------------------------------------------------------------------------------------


def test_sample_parameters_depend_only_on_seed_and_index():
    a, b = config(samples=200), DatasetConfig(samples=5, seed=SEED, cells=7, spacing=0.05)
    target = scene_from_dict({"table": {"height": 0.75}, "target": TARGET}).target
    specs = [draw_sample(a, i) for i in range(200)]
    assert specs[:5] == [draw_sample(b, i) for i in range(5)]  # not the count, not the grid
    assert specs == [draw_sample(a, i) for i in range(200)]  # the same on every call
    assert [draw_sample(a, i) for i in (7, 3, 150)] == [specs[7], specs[3], specs[150]]  # not the order
    assert draw_sample(DatasetConfig(seed=SEED + 1), 0) != specs[0]
    for i, s in enumerate(specs):
        assert s.index == i
        assert a.distance_range[0] <= s.distance <= a.distance_range[1]
        assert a.size_range[0] <= s.size <= a.size_range[1]
        assert -np.pi <= s.bearing <= np.pi
        assert np.hypot(*s.position) == pytest.approx(s.distance)
        assert penetration(BoxObstacle(**s.obstacle()), target) <= 0.0
    assert len({(s.distance, s.size) for s in specs}) == len(specs)


def test_cube_is_redrawn_while_it_overlaps_the_cup():
    near = DatasetConfig(distance_range=(0.0, 0.3), size_range=(0.2, 0.5))
    target = scene_from_dict({"table": {"height": 0.75}, "target": TARGET}).target
    for i in range(100):
        s = draw_sample(near, i)
        assert penetration(BoxObstacle(**s.obstacle()), target) <= 0.0
        assert s == draw_sample(near, i)
    with pytest.raises(ErsError, match="distance_range"):
        draw_sample(DatasetConfig(distance_range=(0.0, 0.01), size_range=(0.3, 0.4)), 0)


# ---------------------------------------------------------------------------------------------
# The blocking maps.
# ---------------------------------------------------------------------------------------------


def test_blocking_maps(reference):
    out, samples = reference
    empty = samples[0]["empty_cdgt"]
    assert empty.max() > 0
    for s in samples:
        assert s["blocking"].shape == s["cdgt"].shape == (CELLS, CELLS)
        assert np.array_equal(s["empty_cdgt"], empty)  # the same empty scene for every sample
        assert s["cdgt_max_empty"] == int(empty.max())
        assert np.all(s["cdgt"] <= s["empty_cdgt"])  # an obstacle never adds a grasp (Eq. 1)
        assert np.all(s["cdgt"] >= 0)
        assert np.all((s["blocking"] >= 0) & (s["blocking"] <= 1))
        want = (s["empty_cdgt"].astype(float) - s["cdgt"]) / s["cdgt_max_empty"]
        assert np.allclose(s["blocking"], want, rtol=0, atol=1e-12)
        spec = draw_sample(config(), s["index"])
        assert (s["distance"], s["size"], s["bearing"]) == (spec.distance, spec.size, spec.bearing)
        assert np.array_equal(s["position"], np.array(spec.position))
        # per-direction statuses: 17 per cell, agreeing with the counts; an obstacle only removes grasps
        assert s["status"].shape == s["empty_status"].shape == (CELLS, CELLS, 17)
        assert np.array_equal((s["status"] == 0).sum(axis=2), s["cdgt"])
        assert np.array_equal((s["empty_status"] == 0).sum(axis=2), s["empty_cdgt"])
        assert not np.any((s["status"] == 0) & (s["empty_status"] != 0))
    assert any(s["blocking"].max() > 0 for s in samples)  # some cube blocks something
    assert read_manifest(out)["done"] == list(range(N))


# ---------------------------------------------------------------------------------------------
# Interruptions: a real kill -9 of everything, of one worker, and Ctrl-C.
# ---------------------------------------------------------------------------------------------


def _terminal_signals() -> None:
    """In the child: Ctrl-C's default action, as in a terminal. A suite started in the background by a
    non-interactive shell (``cmd &``, ``nohup``) inherits SIGINT ignored, and Python then never raises
    KeyboardInterrupt: the Ctrl-C test would see the run finish (rc 0)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def start_run(out: Path, cache: Path, log: Path, *extra: str) -> subprocess.Popen:
    with open(log, "w") as f:
        return subprocess.Popen(ers_cmd(*dataset_args(out, cache, N, "--workers", "2", *extra)),
                                stdout=f, stderr=subprocess.STDOUT, start_new_session=True,
                                preexec_fn=_terminal_signals)


def wait_for_first_samples(proc: subprocess.Popen, out: Path, log: Path, timeout: float = 180) -> None:
    deadline = time.monotonic() + timeout
    while not sample_files(out):
        if proc.poll() is not None:
            pytest.fail(f"the run ended (rc {proc.returncode}) before writing a sample: {log.read_text()}")
        if time.monotonic() > deadline:
            os.killpg(proc.pid, signal.SIGKILL)
            pytest.fail("no sample after {timeout} s")
        time.sleep(0.02)


def worker_pids(pid: int) -> list[int]:
    """The pool's worker processes among the children of ``pid`` (not multiprocessing's resource tracker)."""
    kids = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            kids += [int(k) for k in (task / "children").read_text().split()]
        except OSError:
            pass
    out = []
    for k in kids:
        try:
            if "spawn_main" in Path(f"/proc/{k}/cmdline").read_text():
                out.append(k)
        except OSError:
            pass
    return out


def check_killed_folder(out: Path) -> int:
    """What a killed run leaves: complete sample files only (temporaries never look like samples)."""
    files = sample_files(out)
    assert 1 <= len(files) < N, "the run ended before the kill: make it longer"
    for p in files:
        s = read_sample(p)  # every file that looks like a sample is complete
        assert p == sample_path(out, s["index"])
    for p in (out / "samples").iterdir():
        assert p in files or (p.name.startswith(".sample-") and p.name.endswith(".tmp.npz")), p
    m = read_manifest(out)  # the manifest is never half-written
    assert set(m["done"]) <= {int(p.stem.split("-")[1]) for p in files}
    return len(files)


def resume_and_compare(out: Path, cache: Path, reference) -> subprocess.CompletedProcess:
    r = subprocess.run(ers_cmd(*dataset_args(out, cache, N, "--workers", "2", "--resume")),
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert f"{N} of {N} samples done" in r.stdout
    assert not list((out / "samples").glob(".*"))  # stale temporaries are cleaned up
    _, samples = load_dataset(out)
    assert_same_samples(samples, reference[1])
    return r


def test_kill_everything_then_resume(tmp_path, cache, reference):
    out, log = tmp_path / "ds", tmp_path / "log"
    proc = start_run(out, cache, log)
    wait_for_first_samples(proc, out, log)
    os.killpg(proc.pid, signal.SIGKILL)  # the main process and its worker processes
    proc.wait(timeout=30)
    n_kept = check_killed_folder(out)
    # What a kill during a write leaves behind (a temporary) and a sample damaged after the fact:
    # neither is taken for a sample; the damaged one is deleted by finished() and recomputed.
    (out / "samples" / ".sample-000009.12345.tmp.npz").write_bytes(b"PK\x03\x04 half a sample")
    damaged = sample_files(out)[0]
    damaged.write_bytes(damaged.read_bytes()[:100])
    done = finished(out, config())
    assert len(done) == n_kept - 1 and not damaged.exists()
    r = resume_and_compare(out, cache, reference)
    assert f"({N - n_kept + 1} computed now" in r.stdout


def test_lost_worker_is_a_clear_error_then_resume(tmp_path, cache, reference):
    out, log = tmp_path / "ds", tmp_path / "log"
    proc = start_run(out, cache, log)
    wait_for_first_samples(proc, out, log)
    workers = worker_pids(proc.pid)
    assert workers, "no worker process found"
    os.kill(workers[0], signal.SIGKILL)
    try:
        rc = proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    line = one_error_line(log.read_text())
    assert rc == 2
    assert "worker process died" in line and "--resume" in line
    check_killed_folder(out)
    resume_and_compare(out, cache, reference)


def test_ctrl_c_keeps_finished_samples(tmp_path, cache):
    out, log = tmp_path / "ds", tmp_path / "log"
    proc = start_run(out, cache, log)
    wait_for_first_samples(proc, out, log)
    t0 = time.monotonic()
    os.killpg(proc.pid, signal.SIGINT)  # what Ctrl-C in a terminal does
    try:
        rc = proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    text = log.read_text()
    assert rc == 130, text
    assert time.monotonic() - t0 < 15  # does not wait for the samples in flight
    assert "ers: interrupted" in text and "Traceback" not in text
    check_killed_folder(out)


# ---------------------------------------------------------------------------------------------
# Dask.
# ---------------------------------------------------------------------------------------------


def test_dask_local_cluster_equals_local_processes(tmp_path, cache, reference):
    pytest.importorskip("distributed")
    n = 4
    summary = run_dataset(tmp_path / "dask", config(samples=n), workers=2, scheduler="local",
                          progress=False, cache_dir=str(cache))
    assert summary["computed"] == n
    _, samples = load_dataset(tmp_path / "dask")
    assert_same_samples(samples, reference[1][:n])


# ---------------------------------------------------------------------------------------------
# Bad arguments and damaged datasets: exit 2, one line naming the option or the file.
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("args, option", [
    (["--samples", "0"], "--samples"),
    (["--samples", "x"], "--samples"),
    (["--cells", "0"], "--cells"),
    (["--workers", "0"], "--workers"),
    (["--spacing", "-0.1"], "--spacing"),
    (["--seed", "-1"], "--seed"),
    (["--planning-time", "nan"], "--planning-time"),
    (["--scheduler", "not an address"], "--scheduler"),
])
def test_bad_arguments(tmp_path, capsys, args, option):
    base = {"--samples": "2", "--out": str(tmp_path / "ds")}
    for k, v in zip(args[::2], args[1::2]):
        base[k] = v
    argv = ["dataset", *[x for kv in base.items() for x in kv], "--no-progress"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert f"argument {option}:" in err and "Traceback" not in err
    assert not (tmp_path / "ds").exists()


def test_missing_required_options(capsys):
    assert main(["dataset", "--out", "x"]) == 2
    assert "--samples" in capsys.readouterr().err
    assert main(["dataset", "--samples", "3"]) == 2
    assert "--out" in capsys.readouterr().err


@pytest.mark.slow  # 10 s: Dask's connect timeout
def test_unreachable_scheduler(tmp_path, capsys, cache):
    pytest.importorskip("distributed")
    out = tmp_path / "ds"
    t0 = time.monotonic()
    rc = main(dataset_args(out, cache, 2, "--scheduler", "tcp://127.0.0.1:1"))
    assert time.monotonic() - t0 < 30
    assert rc == 2
    line = one_error_line(capsys.readouterr().err)
    assert "--scheduler" in line and "tcp://127.0.0.1:1" in line
    assert not out.exists()  # nothing written: the same command works once the scheduler is up


@pytest.fixture()
def copy_of_reference(tmp_path, reference) -> Path:
    out = tmp_path / "ds"
    shutil.copytree(reference[0], out)
    return out


def test_existing_dataset_needs_resume(copy_of_reference, cache, capsys):
    out = copy_of_reference
    assert main(dataset_args(out, cache)) == 2
    line = one_error_line(capsys.readouterr().err)
    assert str(out) in line and "--resume" in line
    # --resume of a finished dataset computes nothing
    assert main(dataset_args(out, cache, N, "--resume")) == 0
    printed = capsys.readouterr().out
    assert f"{N} of {N} samples done" in printed and "(0 computed now" in printed


def test_resume_with_other_settings(copy_of_reference, cache, capsys):
    out = copy_of_reference
    before = {p.name: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    assert main(dataset_args(out, cache, N, "--resume", "--cells", "4")) == 2  # the last --cells wins
    line = one_error_line(capsys.readouterr().err)
    assert str(out / "manifest.json") in line and "cells" in line
    assert main(dataset_args(out, cache, N, "--resume", "--planning-time", "2")) == 2
    assert "planning_time" in one_error_line(capsys.readouterr().err)
    assert {p.name: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before  # untouched


def test_non_dataset_folder(tmp_path, cache, capsys):
    out = tmp_path / "ds"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    assert main(dataset_args(out, cache)) == 2
    assert "not empty" in one_error_line(capsys.readouterr().err)
    (tmp_path / "file").write_text("x")
    assert main(dataset_args(tmp_path / "file", cache)) == 2
    assert "--out" in one_error_line(capsys.readouterr().err)


def test_corrupt_manifest(copy_of_reference, cache, capsys):
    out = copy_of_reference
    manifest = out / "manifest.json"
    for garbage in (b"\x00\xff\xfe garbage \x80", b'{"dataset_version": 1, "config": {}, "done": []}',
                    b"[1, 2]"):
        manifest.write_bytes(garbage)
        with pytest.raises(ErsError, match="manifest.json"):
            load_dataset(out)
        assert main(dataset_args(out, cache, N, "--resume")) == 2
        assert str(manifest) in one_error_line(capsys.readouterr().err)


def test_corrupt_sample_file(copy_of_reference, cache, reference, capsys):
    out = copy_of_reference
    sample_path(out, 4).unlink()
    with pytest.raises(ErsError, match=re.escape(str(sample_path(out, 4)))):
        load_dataset(out)
    victim = sample_path(out, 3)
    victim.write_bytes(victim.read_bytes()[: victim.stat().st_size // 2])  # truncated
    with pytest.raises(ErsError, match=re.escape(str(victim))) as e:
        load_dataset(out)
    assert "\n" not in str(e.value) and "not a readable sample file" in str(e.value)
    # --resume: the unreadable file is deleted (it would be recomputed anyway), the missing one too
    assert finished(out, config()) == set(range(N)) - {3, 4}
    assert not victim.exists()
    assert main(dataset_args(out, cache, N, "--resume", "--workers", "1")) == 0
    assert "(2 computed now" in capsys.readouterr().out
    _, samples = load_dataset(out)
    assert_same_samples(samples, reference[1])


def test_kill_of_the_main_process_takes_its_workers_along(tmp_path, cache):
    """A kill -9 of the main process alone (not its group) must not leave orphaned workers computing."""
    out, log = tmp_path / "orphans", tmp_path / "orphans.log"
    proc = start_run(out, cache, log)
    try:
        wait_for_first_samples(proc, out, log)
        workers = worker_pids(proc.pid)
        assert workers, "no worker processes found"
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
        deadline = time.monotonic() + 15
        alive = workers
        while alive and time.monotonic() < deadline:
            alive = [w for w in alive if Path(f"/proc/{w}").exists() and "Z" not in _state(w)]
            time.sleep(0.1)
        assert not alive, f"workers {alive} outlived the main process"
    finally:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass


def _state(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0]
    except OSError:
        return "Z"
