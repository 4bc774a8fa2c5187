"""The local pool honours the plugins it is given, with any start method."""

import pytest

from hristudy.core.executor import ExecutorConfig, WorkerError, execute
from hristudy.core.registry import load_plugins
from hristudy.core.study.resolve import resolve_study


def _rows(plan, plugins, **config):
    results = execute(plan.sessions, plugins, None, ExecutorConfig(**config))
    return {spec.key: result.rows for spec, result in results}


def test_each_pool_run_uses_the_plugins_it_is_given(toy_text):
    plain = load_plugins()
    plan = resolve_study(toy_text, plugins=plain, overrides={"participants.count": 1})
    first = _rows(plan, plain, workers=2)
    assert all("faults_loaded" not in r for rows in first.values() for r in rows)
    more = load_plugins(extra=["hristudy_toy.faults"])  # a hook adds a column
    second = _rows(plan, more, workers=2)
    assert all(r["faults_loaded"] == 1.0 for rows in second.values() for r in rows)


@pytest.mark.parametrize("method", ["spawn", "forkserver", "fork"])
def test_start_methods_give_the_in_process_results(toy_text, method):
    plugins = load_plugins()
    plan = resolve_study(toy_text, plugins=plugins, overrides={"participants.count": 1})
    assert _rows(plan, plugins, workers=2, start_method=method) == _rows(plan, plugins, workers=1)


def test_plugins_a_worker_cannot_rebuild_are_refused(toy_text):
    import types

    from hristudy.core.hookspecs import hookimpl

    module = types.ModuleType("object_only_plugin")
    module.hristudy_episode_metrics = hookimpl(lambda record: {"x": 1.0})
    plugins = load_plugins(extra=[module])
    plan = resolve_study(toy_text, plugins=plugins, overrides={"participants.count": 1})
    with pytest.raises(WorkerError, match="differ from the main process's"):
        _rows(plan, plugins, workers=2)


def test_workers_never_run_the_callers_script_again(tmp_path):
    """A script without a ``__main__`` guard runs once (spawn and forkserver would run it
    again in every worker)."""
    import subprocess
    import sys
    from pathlib import Path

    toy = Path(__file__).resolve().parents[1] / "studies" / "toy.toml"
    script = tmp_path / "unguarded.py"
    script.write_text(
        'print("script ran", flush=True)\n'
        "from hristudy.core.cli import main\n"
        f'main(["run", {str(toy)!r}, "--out", {str(tmp_path / "run")!r}, "--no-progress",'
        ' "--workers", "2", "--participants", "1"])\n'
    )
    out = subprocess.run(
        [sys.executable, str(script)], capture_output=True, text=True, timeout=300, check=True
    )
    assert out.stdout.count("script ran") == 1
    assert (tmp_path / "run" / "episodes.csv").is_file()


def test_a_session_sent_to_a_worker_that_just_died_goes_back_to_the_queue():
    # A worker can die right after sending its last result; sending it the next session then
    # fails, and that session must stay queued (not be lost, not be blamed on the death).
    import multiprocessing
    from collections import deque

    from hristudy.core.executor import _Worker

    worker = _Worker.__new__(_Worker)
    worker.conn, other = multiprocessing.Pipe()
    other.close()
    worker.specs, worker.started = deque(), 0.0
    assert worker.assign("a session") is False
    assert not worker.specs


def test_workers_are_forked_only_while_forking_is_safe():
    import sys
    import threading

    from hristudy.core.executor import _start_method, fork_is_safe

    if not sys.platform.startswith("linux") or "torch" in sys.modules:
        assert not fork_is_safe()
        return
    if threading.active_count() == 1:  # pytest's main thread alone (an earlier test may
        assert _start_method(ExecutorConfig()) == "fork"  # have left a thread behind)
    else:
        assert not fork_is_safe()
    stop = threading.Event()
    thread = threading.Thread(target=stop.wait)
    thread.start()
    try:  # another thread could hold a lock the child inherits: the fork server starts it
        assert not fork_is_safe()
        assert _start_method(ExecutorConfig()) == "forkserver"
    finally:
        stop.set()
        thread.join()
    assert _start_method(ExecutorConfig(start_method="spawn")) == "spawn"


def test_a_run_with_a_progress_bar_starts_its_workers_before_the_bar(
    toy_text, tmp_path, monkeypatch
):
    """The progress display runs a thread: the workers are started before it."""
    import io
    import threading

    from rich.console import Console

    from hristudy.core import executor
    from hristudy.core.run import run_study

    plugins = load_plugins()
    plan = resolve_study(toy_text, plugins=plugins, overrides={"participants.count": 1})
    threads_at_start = []
    before = threading.active_count()
    real_spawn = executor._Pool._spawn

    def spawn(self):
        threads_at_start.append(threading.active_count())
        return real_spawn(self)

    monkeypatch.setattr(executor._Pool, "_spawn", spawn)
    console = Console(file=io.StringIO(), force_terminal=True)
    outcome = run_study(plan, tmp_path / "run", executor=ExecutorConfig(workers=2), console=console)
    assert outcome.ran == len(plan.sessions) and not outcome.failures
    assert threads_at_start == [before, before]  # both started before the bar's thread


def test_closing_the_results_before_reading_any_stops_the_workers(toy_text):
    plugins = load_plugins()
    plan = resolve_study(toy_text, plugins=plugins, overrides={"participants.count": 1})
    results = execute(plan.sessions, plugins, None, ExecutorConfig(workers=2))
    frame = results.gi_frame
    workers = [w.process for w in frame.f_locals["pool"]]
    assert all(p.is_alive() for p in workers)  # started by the call itself
    results.close()
    assert not any(p.is_alive() for p in workers)


def test_a_forked_worker_ended_by_sigterm_just_ends(toy_text):
    """A forked worker inherits the main process's SIGTERM handler (the run's, which raises
    KeyboardInterrupt); the worker must end as killed by SIGTERM, its session (if one was
    running) failing alone."""
    import os
    import signal

    plugins = load_plugins()
    plan = resolve_study(toy_text, plugins=plugins, overrides={"participants.count": 2})

    def interrupt(*_):
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, interrupt)
    try:
        results = execute(
            plan.sessions, plugins, None, ExecutorConfig(workers=2, start_method="fork")
        )
        victim = results.gi_frame.f_locals["pool"][0].process
        _wait_until_it_ignores_sigint(victim.pid)  # its own handlers are set up by then
        os.kill(victim.pid, signal.SIGTERM)
        outcomes = list(results)
    finally:
        signal.signal(signal.SIGTERM, previous)
    assert victim.exitcode == -signal.SIGTERM
    assert len(outcomes) == len(plan.sessions)
    errors = [r.error for _, r in outcomes if r.error]
    assert all(e == "worker died: killed by SIGTERM" for e in errors)


def _wait_until_it_ignores_sigint(pid: int, timeout: float = 30.0) -> None:
    """Wait until process ``pid`` has set SIGINT to ignored (a worker does so right after
    resetting SIGTERM; Linux /proc)."""
    import signal
    import time

    deadline = time.monotonic() + timeout
    bit = 1 << (signal.SIGINT - 1)
    while time.monotonic() < deadline:
        with open(f"/proc/{pid}/status") as status:
            fields = dict(line.split(":", 1) for line in status if ":" in line)
        if int(fields["SigIgn"], 16) & bit:
            return
        time.sleep(0.01)
    raise AssertionError(f"worker {pid} never set up its signal handlers")
