"""The guide search's engine: trials evaluated in fixed groups, the groups sent to workers in tasks.

The trials of a phase (the scan, then each generation of the refinement) are split in order into groups
of ``_BATCH`` trials: a group is the unit of arithmetic (:func:`gscad.compass._search_trials._evaluate`
traces the guides of a group together), so a row depends only on its group, never on the executor or the
number of workers. The groups of a phase are submitted at once, packed into tasks of one or more groups
(:func:`_tasks`: one group per task, more when the phase has more than ``_TASKS_PER_WORKER`` groups per
worker, so that a worker evaluates many trials per task); how they are packed is a scheduling detail that
changes no row. Results are taken in order, group by group, so progress, the budget, the callback and
Ctrl-C act after each group exactly as in-process.

Runners: in-process (:func:`_run_here`), any ``concurrent.futures.Executor`` (:func:`_run_executor`; a
pool made by :func:`gscad.compass.search.search_guides` installs the problem once per worker with
:func:`_worker_init`, another executor gets the payload with each task) and a ``distributed.Client``
(:func:`_run_actors`: the payload is scattered to every worker once, and one :class:`_Actor` per worker
holds the problem; the client calls the actors directly, one message each way instead of a task's trip
through the scheduler, and a call that fails is run again as a plain task). :class:`_Engine` keeps the
table, the cache and the best row. The worker functions are pickled by this module's path. Internal to
:mod:`gscad.compass.search`.
"""

from __future__ import annotations

import math
import signal
import sys
import time
from collections import OrderedDict
from concurrent.futures import Executor
from typing import Any, Callable, Iterator

from gscad.compass._search_trials import _evaluate, _Problem

__all__: list[str] = []  # internal: _Engine, _Progress, _Stop, _worker_init, _run_tasks, _Actor, _BATCH

_BATCH = 16  # trials per group (the unit of arithmetic); fixed so that results do not depend on the executor
_TASKS_PER_WORKER = 8  # a phase is sent in at most this many tasks per worker (more groups: several per task)
_KEEP = 4  # problems a worker process keeps (searches sharing a cluster)


# ---------------------------------------------------------------------------------------------- workers
_WORKER: "OrderedDict[str, _Problem]" = OrderedDict()


def _worker_init(token: str, payload: dict) -> None:  # pragma: no cover - runs in the pool's processes
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's business
    _WORKER[token] = _Problem(payload)


def _problem(token: str, payload: dict | None) -> _Problem:
    """The problem of a search in this worker process, built from ``payload`` the first time."""
    prob = _WORKER.get(token)
    if prob is None:
        if payload is None:  # pragma: no cover - a pool without the initializer
            raise RuntimeError("search worker has no problem installed")
        prob = _WORKER[token] = _Problem(payload)
        while len(_WORKER) > _KEEP:
            _WORKER.popitem(last=False)
    return prob


def _run_tasks(token: str, payload: dict | None, groups: list[list[tuple]]) -> list[list[dict]]:
    """Evaluate a task (groups of trials) in a worker: the rows of each group, group by group."""
    prob = _problem(token, payload)
    return [_evaluate(prob, g) for g in groups]


def _tasks(groups: list[list[tuple]], workers: int) -> list[list[list[tuple]]]:
    """Consecutive groups packed into tasks: one group each, or ceil(groups / (_TASKS_PER_WORKER x
    workers)) each when a phase has more groups than that (fewer, longer tasks)."""
    per = max(1, math.ceil(len(groups) / (_TASKS_PER_WORKER * max(int(workers), 1))))
    return [groups[k:k + per] for k in range(0, len(groups), per)]


def _run_here(problem: _Problem, groups: list[list[tuple]]) -> Iterator[list[dict]]:
    """In-process evaluation, group by group."""
    for g in groups:
        yield _evaluate(problem, g)


def _run_executor(executor: Executor, token: str, payload: dict | None, workers: int,
                  groups: list[list[tuple]]) -> Iterator[list[dict]]:
    """Every task of the phase submitted at once to a concurrent.futures Executor; rows in order."""
    futures = [executor.submit(_run_tasks, token, payload, t) for t in _tasks(groups, workers)]
    try:
        for f in futures:
            yield from f.result()
    finally:  # done, an error, Ctrl-C or the consumer stopped (budget, callback): drop what is left
        for f in futures:
            f.cancel()


class _Actor:  # pragma: no cover - lives on a dask worker
    """The problem of one search on one dask worker (a ``distributed`` actor): the client calls
    :meth:`run` on the worker directly, one message each way, where a task makes six (client, scheduler,
    worker, scheduler, client, worker for the result) and costs ~13 ms a round trip on a LocalCluster.
    The groups run in the worker's own thread pool (its ``nthreads``), not in the actor's single thread."""

    def __init__(self, payload: dict) -> None:
        self.problem = _Problem(payload)

    async def run(self, groups: list[list[tuple]]) -> list[list[dict]]:
        import asyncio

        from distributed import get_worker

        pool = get_worker().executors["default"]
        return await asyncio.get_running_loop().run_in_executor(pool, _evaluate_groups, self.problem, groups)


def _evaluate_groups(problem: _Problem, groups: list[list[tuple]]) -> list[list[dict]]:
    return [_evaluate(problem, g) for g in groups]


def _run_actors(client: Any, slots: list, token: str, payload: Any, groups: list[list[tuple]]
                ) -> Iterator[list[dict]]:
    """The tasks of the phase sent at once to the actors (``slots``: one entry per worker thread, task k
    to slot k mod len(slots)); rows in order. A call that fails (a worker lost) is run again as a dask
    task (:func:`_run_tasks`, placed by the scheduler), so a lost worker costs time, not the search."""
    tasks = _tasks(groups, len(slots))
    calls = [slots[k % len(slots)].run(t) for k, t in enumerate(tasks)]
    for t, call in zip(tasks, calls):
        try:
            out = call.result()
        except Exception:  # noqa: BLE001 - the trials' own errors are rows; this is the cluster's
            out = client.submit(_run_tasks, token, payload, t, pure=False).result()
        yield from out


# ---------------------------------------------------------------------------------------------- engine
class _Progress:
    def __init__(self, total: int, enabled: bool) -> None:
        self.total, self.enabled, self.n, self.bar = total, enabled, 0, None
        self._last = 0.0
        if enabled:
            try:
                from tqdm.auto import tqdm

                self.bar = tqdm(total=total, desc="guide search", unit="trial", file=sys.stderr)
            except ImportError:  # pragma: no cover - tqdm is optional
                self.bar = None

    def update(self, k: int, best: dict | None) -> None:
        self.n += k
        if not self.enabled:
            return
        info = "no feasible trial yet" if best is None or not best["feasible"] else \
            f"best {best['objective']:.4g}"
        if self.bar is not None:
            self.bar.update(k)
            self.bar.set_postfix_str(info, refresh=False)
        elif time.monotonic() - self._last > 0.5 or self.n >= self.total:
            self._last = time.monotonic()
            sys.stderr.write(f"\rguide search: {self.n}/{self.total} trials, {info}   ")
            sys.stderr.flush()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
        elif self.enabled:
            sys.stderr.write("\n")


class _Stop(Exception):
    """The trial budget is spent or the callback asked to stop."""


class _Engine:
    """Evaluates trials in fixed groups through a runner, caches them and keeps the table.

    runner(groups) -> iterator of the rows of each group, in order (see the module's runners)."""

    def __init__(self, problem: _Problem, runner: Callable[[list[list[tuple]]], Iterator[list[dict]]],
                 budget: int, progress: _Progress, callback: Callable | None) -> None:
        self.problem, self.runner = problem, runner
        self.budget, self.progress, self.callback = budget, progress, callback
        self.rows: list[dict] = []
        self.cache: dict[tuple, dict] = {}
        self.best: dict | None = None
        self.phase = "scan"

    def _better(self, r: dict) -> bool:
        b = self.best
        return b is None or (r["score"], r["trial"]) < (b["score"], b["trial"])

    def evaluate(self, trials: list[tuple]) -> list[dict]:
        """Rows of the trials, in order; new ones are evaluated (as many as the budget allows)."""
        todo = list(dict.fromkeys(t for t in trials if t not in self.cache))
        spare = self.budget - len(self.rows)
        if len(todo) > spare:
            todo = todo[:max(spare, 0)]
        groups = [todo[k:k + _BATCH] for k in range(0, len(todo), _BATCH)]
        results = self.runner(groups)
        try:
            for group, rows in zip(groups, results):
                for t, r in zip(group, rows):
                    r["trial"] = len(self.rows)
                    r["phase"] = self.phase
                    self.rows.append(r)
                    self.cache[t] = r
                    if self._better(r):
                        self.best = r
                self.progress.update(len(group), self.best)
                state = {"evaluations": len(self.rows), "best": self.best, "phase": self.phase}
                if self.callback is not None and self.callback(state):
                    raise _Stop("stopped by the callback")
        finally:
            results.close()  # cancels the tasks not yet taken
        missing = [t for t in trials if t not in self.cache]
        if missing:
            raise _Stop(f"the trial budget ({self.budget}) is spent")
        return [self.cache[t] for t in trials]
