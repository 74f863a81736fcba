"""Hostile process handling, second battery: ``kill -9`` of a parallel batch leaves no worker alive,
SIGTERM of a parallel batch or sweep is the documented interrupt (exit 130, the runs in progress keep
their anytime result), a signal during start-up is one line, ``--jobs`` / ``--dask-local`` never start
more processes than the machine has cores."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import rexfs.cli
import rexfs.experiments.runner as runner
from rexfs.cli import main
from rexfs.search.parallel import max_workers

ROOT = Path(__file__).resolve().parents[1]
PRISM = ROOT / "configs" / "paper_prism3d_coarse.toml"
CASE1 = ROOT / "configs" / "example_case1.toml"
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}


def cli_argv(*args) -> list[str]:
    return [sys.executable, "-m", "rexfs.cli", *map(str, args)]


def prism_batch(tmp_path: Path, names=("a", "b", "c")) -> list[Path]:
    """Copies of the coarse prism config, each a run of some seconds with --method exhaustive."""
    paths = []
    for n in names:
        p = tmp_path / f"{n}.toml"
        p.write_text(PRISM.read_text().replace('name = "paper_prism3d_coarse"', f'name = "{n}"'))
        paths.append(p)
    return paths


def descendants(pid: int) -> set[int]:
    """The live processes below ``pid`` (from /proc: no psutil), zombies excluded."""
    children: dict[int, list[int]] = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                fields = (d / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if fields[0] != "Z":
                children.setdefault(int(fields[1]), []).append(int(d.name))
    found, todo = set(), [pid]
    while todo:
        for c in children.get(todo.pop(), []):
            found.add(c)
            todo.append(c)
    return found


def alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def wait_for(predicate, timeout: float) -> bool:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if predicate():
            return True
        time.sleep(0.05)
    return predicate()


def test_kill_9_of_a_parallel_batch_leaves_no_worker_alive(tmp_path):
    out = tmp_path / "out"
    proc = subprocess.Popen(cli_argv("run", *prism_batch(tmp_path), "--method", "exhaustive", "--jobs", 2, "--out", out,
                                  "--quiet"), env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    # two runs staged: both workers busy (each has its loky and multiprocessing helpers beside it)
    assert wait_for(lambda: len(list(out.glob(".*.tmp-*"))) >= 2, 60)
    kids = descendants(proc.pid)
    assert len(kids) >= 2
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert wait_for(lambda: not any(alive(k) for k in kids), 5), [k for k in kids if alive(k)]
    assert not list(out.glob(".*.tmp-*"))  # the workers deleted their staged run folders


def _stop_batch(tmp_path, argv, sig, staged=2):
    out = tmp_path / "out"
    proc = subprocess.Popen(cli_argv(*argv, "--out", out), env=ENV, cwd=tmp_path, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, preexec_fn=_default_signals)
    assert wait_for(lambda: len(list(out.glob(".*.tmp-*"))) >= staged, 60)
    kids = descendants(proc.pid)
    time.sleep(0.3)
    t0 = time.monotonic()
    proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=30)
    assert time.monotonic() - t0 < 5
    assert wait_for(lambda: not any(alive(k) for k in kids), 5)
    return proc.returncode, stdout, stderr, out


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_signal_of_a_parallel_batch_is_the_documented_interrupt(tmp_path, sig):
    argv = ["run", *prism_batch(tmp_path), "--method", "exhaustive", "--jobs", 2]
    rc, stdout, stderr, out = _stop_batch(tmp_path, argv, sig)
    assert rc == 130, (rc, stderr)
    assert "Traceback" not in stderr and "leaked" not in stderr and "warn" not in stderr.lower(), stderr
    last = stderr.strip().splitlines()[-1]
    assert last.startswith(f"rexfs: interrupted ({signal.Signals(sig).name})") and "anytime result" in last
    assert "3 interrupted" in stdout
    results = [json.loads(p.read_text()) for p in out.glob("*/result.json")]
    assert len(results) == 2 and {r["status"] for r in results} == {"interrupted"}  # the runs in progress
    assert not list(out.glob(".*.tmp-*")) and not list(out.glob(".rexfs-stop-*"))
    index = (out / "index.csv").read_text()
    assert index.count(",interrupted,") == 3 and index.count("not started") == 1


def test_sigterm_of_a_parallel_sweep_and_its_rerun(tmp_path):
    (tmp_path / "case.toml").write_text(PRISM.read_text().replace('method = "auto"', 'method = "exhaustive"'))
    (tmp_path / "s.sweep.toml").write_text('base = "case.toml"\n[grid]\n"grasp.mu" = [0.3, 0.35, 0.4]\n')
    argv = ["sweep", tmp_path / "s.sweep.toml", "--jobs", 2, "--quiet"]
    rc, _, stderr, out = _stop_batch(tmp_path, argv, signal.SIGTERM)
    assert rc == 130 and "Traceback" not in stderr and "leaked" not in stderr
    stopped = {p.parent.name for p in out.glob("*/result.json")}
    assert len(stopped) == 2
    _, specs = runner.expand_sweep(tmp_path / "s.sweep.toml")
    assert {s.folder_name for s in specs} >= stopped
    # an interrupted run is not an answer: the next invocation runs it again, without --retry-failed
    assert all(runner._previous(s, out) is None for s in specs)


def _default_signals():
    """In the child: SIGINT and SIGTERM at their defaults, whatever the test runner inherited (a job
    started in the background of a non-interactive shell ignores SIGINT, and so would rexfs)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def test_sigint_or_sigterm_during_start_up_is_one_line(tmp_path):
    # (a signal earlier than the command's own first line cannot be handled by it: the process is still
    # Python's start-up; from its first line the start-up guard, rexfs._entry, answers it -- tested below)
    for sig, delay in ((signal.SIGINT, 0.25), (signal.SIGTERM, 0.25), (signal.SIGTERM, 0.5)):
        proc = subprocess.Popen(cli_argv("run", PRISM, "--method", "exhaustive", "--out", tmp_path / "out"), env=ENV,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                preexec_fn=_default_signals)
        time.sleep(delay)  # reading the config, importing the job kinds, or the search's first steps
        proc.send_signal(sig)
        _, stderr = proc.communicate(timeout=30)
        assert proc.returncode == 130, (sig, delay, proc.returncode, stderr)
        assert "Traceback" not in stderr and "KeyboardInterrupt" not in stderr, stderr


def test_keyboard_interrupt_anywhere_in_main_is_one_line(capsys, monkeypatch):
    def parser():
        raise KeyboardInterrupt

    monkeypatch.setattr(rexfs.cli, "build_parser", parser)
    assert main(["run", str(CASE1)]) == 130
    assert capsys.readouterr().err.strip() == "rexfs: interrupted"


def test_sigterm_handler_is_restored_after_main(tmp_path, capsys):
    before = signal.getsignal(signal.SIGTERM)
    assert main(["schema", "sweep"]) == 0
    assert signal.getsignal(signal.SIGTERM) == before


def test_jobs_beyond_the_cores_are_capped_and_said(tmp_path, capsys, monkeypatch):
    seen = {}
    real = runner.run_specs

    def spy(specs, out, **kwargs):
        seen.update(kwargs)
        return real(specs, out, **kwargs)

    monkeypatch.setattr(runner, "run_specs", spy)
    a = tmp_path / "a.toml"
    a.write_text(CASE1.read_text())
    assert main(["run", str(a), "--jobs", "100000", "--out", str(tmp_path / "out"), "--quiet"]) == 0
    assert seen["jobs"] == max_workers()
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--jobs 100000" in err[0] and f"using {max_workers()}" in err[0], err


def test_dask_local_beyond_the_cores_is_capped_before_any_process_starts(tmp_path, capsys, monkeypatch):
    asked = []

    def no_cluster(dask, dask_local):
        asked.append(dask_local)
        raise KeyboardInterrupt  # stop here: no cluster is started by this test

    monkeypatch.setattr(runner, "dask_client", no_cluster)
    assert main(["run", str(CASE1), "--dask-local", "1000", "--out", str(tmp_path / "out"), "--quiet"]) == 130
    assert asked == [max_workers()]
    err = capsys.readouterr().err.strip().splitlines()
    assert "--dask-local 1000" in err[0] and f"using {max_workers()}" in err[0], err


def test_search_jobs_beyond_the_cores_are_capped(capsys, monkeypatch):
    """[search] jobs = N deals the search into N parts as asked, on at most as many processes as cores."""
    from rexfs import GraspProblem, solve
    from rexfs import wrench_set as ws
    from rexfs.geometry import paper_prism
    from rexfs.search import fast, parallel

    monkeypatch.setattr(fast, "PARALLEL_SPLIT", 64)  # deal the search out early, even on a small instance
    monkeypatch.setattr(parallel, "max_workers", lambda: 1)  # a one-core machine: the parts run in this process
    obj, c = paper_prism(5, 2)
    p = GraspProblem(c, ws.paper_box(obj.measure, obj.gamma), 3)
    a, b = solve(p, "fast"), solve(p, "fast", jobs=3)
    assert b.counters.get("jobs") == 3 and b.rho == pytest.approx(a.rho, rel=1e-9) and b.contacts == a.contacts
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["rexfs: search.jobs 3 is more than the 1 core(s) of this machine: using 1"], err


def test_local_dask_workers_ignore_the_terminal_s_ctrl_c(tmp_path):
    """Ctrl-C reaches the whole process group: the local cluster's workers ignore it, so only rexfs
    handles it (stops, writes the anytime result, closes the cluster): no worker tracebacks."""
    before = signal.getsignal(signal.SIGINT)
    client, cluster = runner.dask_client(None, 1)
    try:
        pids = list(client.run(os.getpid).values())
        assert pids
        for pid in pids:
            status = Path(f"/proc/{pid}/status").read_text()
            ignored = int(next(line.split()[1] for line in status.splitlines() if line.startswith("SigIgn")), 16)
            assert ignored & (1 << (signal.SIGINT - 1)) and ignored & (1 << (signal.SIGTERM - 1))
        assert signal.getsignal(signal.SIGINT) == before  # this process keeps its own handling
    finally:
        runner.close_dask(client, cluster)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_the_start_up_guard_ends_a_signal_before_main_with_one_line(sig):
    """rexfs._entry: installed before the command's modules load (every entry: the console script and
    ``-m rexfs`` through rexfs.__main__.run, ``-m rexfs.cli`` at its top), a signal then is one line
    and exit 130 -- deterministic here: the child signals itself right after the guard, mid-import."""
    code = ("import os, signal, time; from rexfs._entry import guard; guard(); "
            f"os.kill(os.getpid(), {int(sig)}); time.sleep(5)")
    proc = subprocess.run([sys.executable, "-c", code], env=ENV, capture_output=True, text=True, timeout=30,
                          preexec_fn=_default_signals)
    assert proc.returncode == 130 and proc.stderr == "rexfs: interrupted\n", (proc.returncode, proc.stderr)


def test_main_hands_the_signals_back_and_every_entry_guards_first():
    import inspect

    import rexfs.__main__ as entry
    from rexfs import _entry

    old = signal.getsignal(signal.SIGINT)
    try:
        signal.signal(signal.SIGINT, signal.default_int_handler)  # as a terminal gives it (a background job: ignored)
        _entry.guard()
        assert signal.getsignal(signal.SIGINT) is _entry._early
        _entry.restore()
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # ignored by the parent: the guard leaves it ignored
        _entry.guard()
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, old)
    assert inspect.getsource(entry.run).index("guard()") < inspect.getsource(entry.run).index("from .cli")
    toml = (Path(__file__).resolve().parents[1] / "pyproject.toml").read_text()
    assert 'rexfs = "rexfs.__main__:run"' in toml
    cli = (Path(__file__).resolve().parents[1] / "rexfs" / "cli.py").read_text()
    assert cli.index("guard()") < cli.index("import argparse")
