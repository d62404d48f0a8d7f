"""Running claims: seeds, engines, summaries.

Seeds
-----
One root seed. Trial ``t`` of claim ``c`` draws its instance from
``SeedSequence(root, spawn_key=(key(c), t))``, where ``key(c)`` is the CRC-32 of the claim id
(or of its ``instance_key``, shared by claims that must meet the same instances):
exactly the child that ``SeedSequence(root).spawn`` would give at spawn position ``key(c)`` and
then ``t``, but independent of which other claims run and in which order. A trial's result is a
pure function of (claim, root seed, trial, budget, and the claim's number of trials, since a
statistical claim decides each trial at its level divided by it), so results do not depend on
the engine or on the number of workers (tested).

Engines
-------
``serial``; ``joblib`` (loky processes, ``workers`` of them); ``dask`` (a
``distributed.Client`` on ``scheduler`` if given, else a loopback ``LocalCluster`` with
``workers`` single-threaded processes). Trials are yielded as they finish, so the caller can
store each one at once. A joblib worker ends within a second of the process that started it:
loky's workers outlive a kill -9 of their parent otherwise (with their resource trackers).
"""

from __future__ import annotations

import os
import signal
import threading
import time
import traceback
import zlib

import numpy as np

from theory.errors import InvalidArgumentError
from theory.validation import integer

__all__ = ["ENGINES", "claim_key", "run_trial", "run_trials", "summarize", "trial_rng"]

ENGINES = ("serial", "joblib", "dask")
SCHEDULER_TIMEOUT = "5s"


def claim_key(claim_id):
    return zlib.crc32(claim_id.encode("utf-8"))


def trial_rng(root_seed, claim_id, trial):
    """The generator of one trial (module docstring)."""
    seq = np.random.SeedSequence(int(root_seed), spawn_key=(claim_key(claim_id), int(trial)))
    return np.random.default_rng(seq)


def run_trial(claim_id, root_seed, trial, budget, n_trials=None):
    """Sample and evaluate one trial; never raises (an exception becomes the trial's error).

    ``n_trials`` is the number of trials the claim runs (default: the budget's); a statistical
    claim decides each trial at its level divided by it (:class:`checks.claim.Claim`)."""
    from checks.registry import get_claim

    claim = get_claim(claim_id)
    start = time.perf_counter()
    record = {
        "claim_id": claim_id,
        "trial": int(trial),
        "margin": None,
        "held": None,
        "outcome": None,
        "error": None,
    }
    try:
        instance = claim.sample(
            trial_rng(root_seed, claim.seed_key, trial), **claim.size(budget, n_trials, trial)
        )
        outcome = claim.evaluate(instance)
        doc = outcome.to_dict()
        record.update(margin=doc["margin"], held=doc["held"], outcome=doc)
        if doc["margin"] is None:
            record["error"] = "margin is not a finite number"
    except Exception as exc:  # a crashing trial is a result, reported as unexpected
        record["error"] = f"{type(exc).__name__}: {exc}\n{traceback.format_exc(limit=6)}"
    record["seconds"] = time.perf_counter() - start
    return record


_watched_parent = None


def _exit_with_parent():
    """Start (once per process) a daemon thread that ends this worker process when its parent
    is gone, i.e. when ``os.getppid()`` changes (the orphan is re-parented)."""
    global _watched_parent
    if _watched_parent is not None:
        return
    _watched_parent = os.getppid()

    def watch():
        while os.getppid() == _watched_parent:
            time.sleep(1.0)
        os._exit(1)

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()


def _worker_trial(claim_id, root_seed, trial, budget, n_trials):
    _exit_with_parent()
    return run_trial(claim_id, root_seed, trial, budget, n_trials)


def _started_pool(workers):
    """A joblib ``Parallel`` (loky) whose worker processes are already running, started with
    SIGINT ignored: Ctrl-C reaches the terminal's whole process group, and the parent, which
    stores what finished and stops the workers, is the one that must see it (a worker starting
    up printed its own KeyboardInterrupt traceback). Starting them eagerly uses loky's
    ``_ensure_executor_running``; without it they start on the first trial, as before. The
    parent ignores Ctrl-C only while they start."""
    from joblib import Parallel

    parallel = Parallel(n_jobs=workers, backend="loky", return_as="generator_unordered")
    main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
    try:
        parallel.__enter__()
        executor = getattr(parallel._backend, "_workers", None)
        start = getattr(executor, "_ensure_executor_running", None)
        if start is not None:
            start()
    finally:
        if main:
            signal.signal(signal.SIGINT, previous)
    return parallel


# trials submitted to a dask scheduler ahead of their results (its workers' queues stay full
# while the client holds a bounded number of futures)
DASK_IN_FLIGHT = 1000


def _check_engine(engine, workers):
    if engine not in ENGINES:
        raise InvalidArgumentError(f"engine must be one of {ENGINES}, got {engine!r}")
    integer(workers, "workers")


def run_trials(tasks, *, root_seed, budget, engine="serial", workers=1, scheduler=None, plan=None):
    """Run ``tasks`` (an iterable of ``(claim_id, trial)``, consumed as trials are dispatched,
    so it may be a generator of any length) and yield records as they finish.

    ``plan`` maps a claim id to its number of trials in this run (default: the budget's)."""
    import itertools

    _check_engine(engine, workers)
    tasks = iter(tasks)
    first = next(tasks, None)
    if first is None:
        return
    tasks = itertools.chain([first], tasks)
    plan = plan or {}
    if engine == "serial":
        for claim_id, trial in tasks:
            yield run_trial(claim_id, root_seed, trial, budget, plan.get(claim_id))
    elif engine == "joblib":
        from joblib import delayed

        parallel = _started_pool(workers)
        try:
            yield from parallel(
                delayed(_worker_trial)(c, root_seed, t, budget, plan.get(c)) for c, t in tasks
            )
        finally:
            parallel.__exit__(None, None, None)
    else:
        from dask.distributed import Client, LocalCluster, as_completed

        cluster = None
        if scheduler is None:
            cluster = LocalCluster(
                n_workers=workers,
                threads_per_worker=1,
                processes=True,
                host="127.0.0.1",
                dashboard_address=None,
                silence_logs=40,
            )
            client = Client(cluster)
        else:
            try:
                client = Client(scheduler, timeout=SCHEDULER_TIMEOUT)
            except (OSError, TimeoutError, ValueError, TypeError) as exc:
                raise InvalidArgumentError(
                    f"cannot use the dask scheduler at {scheduler!r} (waited "
                    f"{SCHEDULER_TIMEOUT}): {type(exc).__name__}: {exc}"
                ) from None
        try:
            # a window of trials in flight, refilled as they finish, not every future at once
            def submit(task):
                claim_id, trial = task
                return client.submit(
                    run_trial, claim_id, root_seed, trial, budget, plan.get(claim_id), pure=False
                )

            window = [submit(task) for task in itertools.islice(tasks, DASK_IN_FLIGHT)]
            finished = as_completed(window)
            for future in finished:
                following = next(tasks, None)
                if following is not None:
                    finished.add(submit(following))
                yield future.result()
        finally:
            client.close()
            if cluster is not None:
                cluster.close()


def summarize(claim, records):
    """Per-claim summary: trials, held, failed (a margin on the wrong side), errors (the trial
    raised; their first distinct messages in ``error_messages``), worst margin and trial,
    verdict.

    The worst trial is the one closest to contradicting the claim's expectation: the smallest
    margin for a theorem, the largest for a counterexample claim.
    """
    from checks.claim import verdict

    margins = [r["margin"] for r in records]
    valid = [(r["margin"], r["trial"]) for r in records if r["margin"] is not None]
    errors = [r for r in records if r["error"]]
    worst = None
    if valid:
        worst = min(valid) if claim.expect == "holds" else max(valid)
    held = sum(1 for r in records if r["held"])
    v = verdict(claim.expect, margins)
    if errors:
        v = "unexpected"
    messages = list(dict.fromkeys(r["error"].splitlines()[0] for r in errors))
    return {
        "id": claim.id,
        "expect": claim.expect,
        "trials": len(records),
        "held": held,
        # a trial that raised neither held nor failed: it is an error, counted apart
        "failed": len(records) - held - len(errors),
        "errors": len(errors),
        "error_messages": messages[:5],
        "worst_margin": None if worst is None else worst[0],
        "worst_trial": None if worst is None else worst[1],
        "seconds": round(sum(r["seconds"] for r in records), 4),
        "verdict": v,
    }
