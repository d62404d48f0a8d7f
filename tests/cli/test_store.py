"""The results store under stress: processes that create one store at once, kills at the first
write, files that are not stores, a full disk, outputs that cannot be written."""

import json
import os
import shutil
import signal
import sqlite3
import subprocess
import sys
import time

import pytest

from checks.cli import main
from checks.store import ResultsStore
from theory.errors import StoreError

CHEAP = ["belief-update-bayes", "bellman-operator-contraction", "shaping-shifts-every-policy-value"]
ENV = dict(os.environ, PYTHONUNBUFFERED="1")
CLI = [sys.executable, "-m", "checks.cli"]  # the command line, as a subprocess

# One writer: open (creating if needed), record a run, store its trials. Only checks.store is
# imported, so that many of these start within the same few milliseconds.
_WRITER = """
import sys
from checks.store import ResultsStore
path, tag, n = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
with ResultsStore(path) as store:
    run = store.new_run(version="test", seed=tag, budget="quick", plan={"c": n})
    for t in range(n):
        store.add_trial(run, {"claim_id": "c", "trial": t, "margin": float(tag), "held": True,
                              "outcome": None, "error": None, "seconds": 0.0})
"""


def _count(path, sql):
    con = sqlite3.connect(path)
    try:
        return con.execute(sql).fetchall()
    finally:
        con.close()


def test_processes_creating_one_new_store_at_once_keep_every_run(tmp_path):
    """Two runs started at once into a new store lost a whole run (both exiting 0), a trial, or
    crashed (8 of 18 tries): each had built the store aside and renamed it over the other's.
    Here 4 writers start together into a new store, 50 times."""
    processes, trials = 4, 20
    for attempt in range(50):
        path = str(tmp_path / f"s{attempt}.sqlite")
        writers = [
            subprocess.Popen([sys.executable, "-c", _WRITER, path, str(tag), str(trials)])
            for tag in range(processes)
        ]
        codes = [w.wait(timeout=120) for w in writers]
        assert codes == [0] * processes, f"attempt {attempt}: exit codes {codes}"
        runs = _count(path, "SELECT seed FROM runs ORDER BY seed")
        assert runs == [(tag,) for tag in range(processes)], f"attempt {attempt}: runs {runs}"
        per_run = _count(path, "SELECT run_id, COUNT(*) FROM trials GROUP BY run_id")
        assert sorted(n for _, n in per_run) == [trials] * processes, f"attempt {attempt}"


def test_two_command_line_runs_into_a_new_store_are_both_kept(tmp_path):
    """The issue's reproduction, with the command line itself."""
    path = str(tmp_path / "h.sqlite")
    command = [*CLI, "run", *CHEAP, "--store", path]
    runs = [
        subprocess.Popen([*command, "--seed", seed], stderr=subprocess.PIPE, text=True, env=ENV)
        for seed in ("5", "6")
    ]
    for proc in runs:
        _, err = proc.communicate(timeout=300)
        assert proc.returncode == 0, err[-3000:]
    with ResultsStore(path, readonly=True) as store:
        for run_id in (1, 2):
            run = store.run(run_id)
            assert run is not None
            assert len(store.done(run_id)) == sum(run["plan"].values())
        assert {store.run(1)["seed"], store.run(2)["seed"]} == {5, 6}


_KILLED_WHILE_CREATING = """
import os, signal, sqlite3, sys
conn = sqlite3.connect(sys.argv[1], isolation_level=None)
conn.execute("BEGIN IMMEDIATE")
conn.execute("CREATE TABLE runs (run_id INTEGER PRIMARY KEY)")
conn.execute("PRAGMA application_id=1414023235")
os.kill(os.getpid(), signal.SIGKILL)
"""


def test_a_creation_killed_mid_way_leaves_a_store_the_next_open_creates(tmp_path):
    path = tmp_path / "s.sqlite"
    proc = subprocess.run([sys.executable, "-c", _KILLED_WHILE_CREATING, str(path)])
    assert proc.returncode == -signal.SIGKILL
    with ResultsStore(path) as store:
        run_id = store.new_run(version="test", seed=0, budget="quick", plan={"c": 1})
        assert store.run(run_id)["seed"] == 0


def _wait_for(path, sql, value, timeout=60):
    deadline = time.time() + timeout
    while time.time() < deadline:
        try:
            if os.path.exists(path) and _count(path, sql)[0][0] >= value:
                return True
        except sqlite3.Error:
            pass
        time.sleep(0.05)
    return False


def test_resume_after_a_kill_before_the_first_trial_resumes_the_killed_run(tmp_path):
    """A run killed before its first trial was stored left no trace, so --resume continued the
    store's previous (finished) run and exited 0."""
    path = str(tmp_path / "r.sqlite")
    assert main(["run", "belief-update-bayes", "--trials", "3", "--store", path]) == 0
    slow = subprocess.Popen(
        [*CLI, "run", "bellman-lp-equals-value-iteration", "--trials", "3", "--store", path],
        stderr=subprocess.DEVNULL,
        env=ENV,
    )
    assert _wait_for(path, "SELECT COUNT(*) FROM runs", 2)
    slow.send_signal(signal.SIGKILL)
    slow.wait(timeout=60)
    stored = _count(path, "SELECT COUNT(*) FROM trials WHERE run_id = 2")[0][0]
    out = subprocess.run(
        [*CLI, "run", "--resume", "--store", path, "--json"],
        capture_output=True,
        text=True,
        env=ENV,
    )
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout)
    assert doc["run_id"] == 2 and [c["id"] for c in doc["claims"]] == [
        "bellman-lp-equals-value-iteration"
    ]
    assert doc["claims"][0]["trials"] == 3 and stored < 3


def test_a_failed_command_leaves_no_store_behind(tmp_path, capsys):
    path = tmp_path / "y.sqlite"
    assert main(["run", "no-such-claim", "--store", str(path)]) == 2
    assert "no-such-claim" in capsys.readouterr().err
    assert not path.exists()


def _text(path):
    path.write_text("my notes\n" * 100)


def _empty(path):
    path.write_bytes(b"")


def _one_byte(path):
    path.write_bytes(b"x")


def _truncated(path):
    assert main(["run", *CHEAP, "--trials", "40", "--store", str(path)]) == 0
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


def _foreign(path):
    con = sqlite3.connect(path)
    con.execute("CREATE TABLE customers (id INTEGER)")
    con.commit()
    con.close()


def _newer(path):
    with ResultsStore(path):
        pass
    con = sqlite3.connect(path)
    con.execute("PRAGMA user_version=99")
    con.commit()
    con.close()


BAD_STORES = {
    "text": (_text, "not SQLite"),
    "empty": (_empty, "empty file"),
    "one byte": (_one_byte, "too short to be an SQLite database"),
    "truncated": (_truncated, "damaged"),
    "foreign": (_foreign, "another application"),
    "newer schema": (_newer, "newer theorem-check"),
}
COMMANDS = {
    "run": ["run", "bellman-operator-contraction", "--trials", "1"],
    "resume": ["run", "--resume"],
    "report": ["report"],
    "show": ["show", "bellman-operator-contraction"],
    "audit": ["audit", "theorem_check.vi", "--trials", "1"],
}


@pytest.mark.parametrize("command", list(COMMANDS))
@pytest.mark.parametrize("kind", list(BAD_STORES))
def test_every_command_names_a_bad_store_and_exits_2(kind, command, tmp_path, capsys):
    make, what = BAD_STORES[kind]
    path = tmp_path / "bad.sqlite"
    make(path)
    capsys.readouterr()
    before = path.read_bytes()
    if kind == "empty" and command in ("run", "audit"):
        # an empty file is what SQLite itself creates: a writer makes it a store
        assert main([*COMMANDS[command], "--store", str(path)]) == 0
        return
    assert main([*COMMANDS[command], "--store", str(path)]) == 2
    err = capsys.readouterr().err
    assert str(path) in err and what in err, err
    assert "Traceback" not in err
    assert path.read_bytes() == before  # refused, not repaired or overwritten


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_a_store_in_a_read_only_folder_is_read_but_not_written(tmp_path, capsys):
    folder = tmp_path / "ro"
    folder.mkdir()
    path = folder / "s.sqlite"
    assert main(["run", "bellman-operator-contraction", "--trials", "1", "--store", str(path)]) == 0
    folder.chmod(0o555)
    try:
        assert main(["report", "--store", str(path)]) == 0
        capsys.readouterr()
        assert main(["run", "bellman-operator-contraction", "--store", str(path)]) == 2
        assert str(path) in capsys.readouterr().err
    finally:
        folder.chmod(0o755)


def test_a_full_disk_stops_the_run_with_a_named_error_and_keeps_what_was_stored(
    monkeypatch, tmp_path, capsys
):
    """SQLite's own SQLITE_FULL, provoked by a page limit: the trials stored before it stay,
    and --resume finishes the run once there is room."""
    path = tmp_path / "s.sqlite"
    prepare = ResultsStore._prepare_for_writing

    def small_disk(self):
        prepare(self)
        pages = self.conn.execute("PRAGMA page_count").fetchone()[0]
        self.conn.execute(f"PRAGMA max_page_count={pages + 3}")

    monkeypatch.setattr(ResultsStore, "_prepare_for_writing", small_disk)
    argv = ["run", "bellman-operator-contraction", "--trials", "200", "--store", str(path)]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "full" in err and str(path) in err and "--resume" in err and "Traceback" not in err
    stored = _count(path, "SELECT COUNT(*) FROM trials")[0][0]
    assert 0 < stored < 200
    monkeypatch.setattr(ResultsStore, "_prepare_for_writing", prepare)
    assert main(["run", "--resume", "--store", str(path)]) == 0
    assert _count(path, "SELECT COUNT(*) FROM trials")[0][0] == 200


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["report", "--latex", "/proc/x/y"], "--latex /proc/x/y: cannot create the folder"),
        (["report", "--figures", "{afile}/x"], "cannot create the folder"),
        (["audit", "theorem_check.vi", "--markdown", "/nonexistent/R.md"], "does not exist"),
        (["audit", "theorem_check.vi", "--latex", "{afile}/x"], "cannot create the folder"),
    ],
)
def test_outputs_that_cannot_be_written_are_named_errors(argv, message, tmp_path, capsys):
    store = tmp_path / "s.sqlite"
    assert main(["run", *CHEAP[1:2], "--trials", "1", "--store", str(store)]) == 0
    afile = tmp_path / "afile"
    afile.write_text("")
    argv = [a.replace("{afile}", str(afile)) for a in argv]
    capsys.readouterr()
    before = store.read_bytes()
    assert (
        main(
            [*argv, "--trials", "1", "--store", str(store)]
            if argv[0] == "audit"
            else [*argv, "--store", str(store)]
        )
        == 2
    )
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    if argv[0] == "report":
        assert store.read_bytes() == before


def test_a_store_that_is_a_folder_is_named(tmp_path, capsys):
    folder = tmp_path / "s.sqlite"
    folder.mkdir()
    with pytest.raises(StoreError, match="is a folder"):
        ResultsStore(folder)
    shutil.rmtree(folder)


def test_a_billion_trials_are_generated_as_they_run_not_listed_first(monkeypatch, tmp_path, capsys):
    """`run --trials 1000000000` built a 7.6 GB task list before its first trial."""
    import itertools

    import checks.runner

    original = checks.runner.run_trials

    def two_then_interrupt(tasks, **options):
        assert not isinstance(tasks, (list, tuple))
        yield from itertools.islice(original(tasks, **options), 2)
        raise KeyboardInterrupt

    monkeypatch.setattr(checks.runner, "run_trials", two_then_interrupt)
    path = tmp_path / "s.sqlite"
    began = time.perf_counter()
    argv = ["run", "bellman-operator-contraction", "--trials", "1000000000", "--store", str(path)]
    assert main(argv) == 130
    assert time.perf_counter() - began < 30
    assert "2 trials of run 1 are stored" in capsys.readouterr().err


def test_run_trials_consumes_an_endless_task_stream_lazily():
    import itertools

    from checks.runner import run_trials

    endless = (("bellman-operator-contraction", t) for t in itertools.count())
    for engine, workers in (("serial", 1), ("joblib", 2)):
        records = list(
            itertools.islice(
                run_trials(endless, root_seed=0, budget="quick", engine=engine, workers=workers),
                3,
            )
        )
        assert len(records) == 3


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="signals a process group")
def test_ctrl_c_of_a_joblib_run_prints_no_worker_traceback(tmp_path):
    """Ctrl-C signals the terminal's whole process group: the loky workers printed their own
    KeyboardInterrupt tracebacks under the parent's clean message."""
    path = str(tmp_path / "s.sqlite")
    command = [
        *CLI,
        "run",
        "bellman-lp-equals-value-iteration",
        "--trials",
        "400",
        "--engine",
        "joblib",
        "--workers",
        "2",
        "--store",
        path,
    ]
    proc = subprocess.Popen(
        command,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        env=ENV,
        start_new_session=True,  # its own process group, as a terminal's foreground job
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    assert _wait_for(path, "SELECT COUNT(*) FROM trials", 4)
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err[-3000:]
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err[-3000:]
    assert "continue with `theorem-check run --resume" in err


def _sigint_disposition():
    return signal.getsignal(signal.SIGINT) == signal.SIG_IGN


def test_joblib_workers_start_with_ctrl_c_ignored():
    """The deterministic half of the test above: a worker that starts while Ctrl-C is pressed
    must not be the one to see it (before, each started with Python's default handler and
    printed a KeyboardInterrupt traceback when the signal came during its imports)."""
    from joblib import delayed

    from checks.runner import _started_pool

    parallel = _started_pool(2)
    try:
        assert all(parallel(delayed(_sigint_disposition)() for _ in range(4)))
    finally:
        parallel.__exit__(None, None, None)
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # the parent's again
