"""Benchmark of the guide-curve search on the built-in demo (gscad.data.demo): parallel efficiency.

1,000 trials (a trial = guides + compass net + coverage + stress) at 1.0 m pitch, in one run, ``--repeat``
times in turn: serially (the baseline), with a process pool of 2 workers and on a dask ``LocalCluster`` of
2 worker processes (one
thread each, started under ``gscad.compass.search.DASK_WORKER_CONFIG``: no statistical profiler, no
``MALLOC_TRIM_THRESHOLD_``; started before the clock, its start-up printed apart; ``--dask-defaults`` adds
a run on a cluster with dask's default worker config, which costs about a fifth more CPU per trial). Prints ``name: value unit`` lines:
wall times, the ratio of each to the serial wall (target >= 1.7 with 2 workers), the CPU seconds of the
parent and of the workers (on dask: split into the trial threads and the workers' other threads), the load average before and after each run (other users share the cores), the
serial fraction of the search (wall outside the trial evaluation, from the serial run), the tail of each
run (the wall after the last trial: the exact rebuild of the best, which the parallel runs start ahead
while the workers run the last generations), the per-task overhead of each executor (a task that does
nothing, median of 30; on dask also a call to an actor, as the search makes), the CPU that 1 and 2 busy
processes of this session get (the ceiling of the ratio on a shared machine right now), and whether each table equals
the serial one (it must: the search splits each phase into the same fixed groups whatever runs them).

    python benchmarks/bench_search.py [--trials 1000] [--pitches 1.0] [--workers 2] [--no-dask]
                                      [--dask-defaults] [--repeat 3]

The last lines give each parallel run's ratio over the repeats (median, best, worst).
"""

from __future__ import annotations

import argparse
import math
import os
import resource
import statistics
import time


def _cpu() -> float:
    """CPU seconds of this process and its finished children (the pool's workers once joined)."""
    a, b = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return a.ru_utime + a.ru_stime + b.ru_utime + b.ru_stime


def _load() -> str:
    return " / ".join(f"{x:.2f}" for x in os.getloadavg())


def _noop() -> int:
    return 0


class _Echo:
    """An actor that does nothing, called as the search calls its actors (a coroutine on the worker)."""

    async def run(self, x: int) -> int:
        return x


def _worker_cpu() -> float:
    return time.process_time()


def _thread_cpu(client) -> float:
    """CPU seconds of the task threads of the dask workers (one each: the threads that run the trials),
    asked by a task on each worker (client.run would ask the event loop's thread)."""
    return sum(client.submit(time.thread_time, workers=[w], pure=False, allow_other_workers=False).result()
               for w in client.scheduler_info()["workers"])


def _spin(seconds: float) -> float:
    """Busy-loop for ``seconds`` of wall time; the CPU seconds this process got meanwhile."""
    c, end = time.process_time(), time.perf_counter() + seconds
    while time.perf_counter() < end:
        pass
    return time.process_time() - c


def _cpu_share(processes: int, seconds: float = 3.0) -> float:
    """CPU seconds per wall second that ``processes`` busy processes of this session get together: the
    speed-up the machine grants right now is share(n) / share(1) (Linux's autogroup gives a session one
    share of a busy machine, however many processes it runs)."""
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(processes) as pool:
        return sum(pool.map(_spin, [seconds] * processes)) / seconds


def _same(a: dict, b: dict) -> bool:
    import numpy as np

    from gscad.compass.search import TABLE_COLUMNS

    return all((a[c] == b[c]) if isinstance(a[c], list) else np.array_equal(a[c], b[c]) for c in TABLE_COLUMNS)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--trials", type=int, default=1000)
    ap.add_argument("--pitches", default="1.0")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=3, help="repeats of the serial, pool and dask runs")
    ap.add_argument("--no-dask", action="store_true", help="skip the dask LocalCluster run")
    ap.add_argument("--dask-defaults", action="store_true",
                    help="also run on a LocalCluster with dask's default worker config")
    args = ap.parse_args()
    nw = args.workers

    import gscad.compass._search_engine as engine
    import gscad.compass.search as search
    from gscad.compass.search import DASK_WORKER_CONFIG, SearchSpace, search_guides
    from gscad.data import demo

    t = time.perf_counter()
    domain, target, cutting = demo.domain_surface(), demo.target_surface(), demo.cutting()
    print(f"demo_setup: {time.perf_counter() - t:.2f} s")
    print(f"machine_cores: {os.cpu_count()}")
    print(f"load_average_1_5_15min: {_load()} (other users share the cores)")
    space = SearchSpace(crossing=(math.radians(70), math.radians(110)), kinds=("geodesic", "planar"))
    kw = dict(space=space, seed=0, cutting=cutting)
    search_guides(domain, target, 2.0, demo.tube(), demo.material(), trials=16, max_workers=1, **kw)  # imports

    clients: dict = {}  # run name -> (client, cluster)
    if not args.no_dask:
        import dask
        import distributed

        configs = [(f"dask_{nw}", DASK_WORKER_CONFIG)] + ([(f"dask_{nw}_defaults", {})] if args.dask_defaults
                                                          else [])
        for name, config in configs:
            t = time.perf_counter()
            with dask.config.set(config):
                cluster = distributed.LocalCluster(n_workers=nw, processes=True, threads_per_worker=1,
                                                   dashboard_address=None, silence_logs=40)
            client = distributed.Client(cluster)
            client.run(lambda: __import__("gscad.compass.search"))  # the workers import gscad before the clock
            search_guides(domain, target, 2.0, demo.tube(), demo.material(), trials=32, scheduler=client, **kw)
            print(f"{name}_cluster_startup: {time.perf_counter() - t:.2f} s ({nw} worker processes and a "
                  f"warm-up search, not timed below; worker config {config or 'dask defaults'})")
            lat = []
            for _ in range(30):
                t = time.perf_counter()
                client.submit(_noop, pure=False).result()
                lat.append(time.perf_counter() - t)
            print(f"{name}_task_overhead: {1e3 * statistics.median(lat):.2f} ms per task (median of 30)")
            echo = client.submit(_Echo, actor=True, pure=False).result()
            lat = []
            for _ in range(30):
                t = time.perf_counter()
                echo.run(0).result()
                lat.append(time.perf_counter() - t)
            print(f"{name}_actor_call_overhead: {1e3 * statistics.median(lat):.2f} ms per call (median of 30; "
                  "the search calls one actor per worker, as here)")
            del echo
            clients[name] = (client, cluster)
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(nw) as pool:
        pool.submit(_noop).result()
        lat = []
        for _ in range(30):
            t = time.perf_counter()
            pool.submit(_noop).result()
            lat.append(time.perf_counter() - t)
    print(f"pool_task_overhead: {1e3 * statistics.median(lat):.2f} ms per task (median of 30)")
    try:
        autogroup = open("/proc/sys/kernel/sched_autogroup_enabled").read().strip()
    except OSError:
        autogroup = "unknown"
    one, many = _cpu_share(1), _cpu_share(nw)
    print(f"cpu_share_1_process: {one:.2f} cores (busy loop, 3 s; load {_load()})")
    print(f"cpu_share_{nw}_processes: {many:.2f} cores (busy loops, 3 s; load {_load()})")
    print(f"ceiling_ratio: {many / one:.2f} (the most {nw} workers can gain over 1 right now; "
          f"sched_autogroup_enabled = {autogroup})")

    ratios: dict = {}  # (pitch, run name) -> the ratio of each repeat
    of_ceiling: dict = {}  # (pitch, run name) -> each repeat's ratio / the ceiling measured before it
    for pitch, rep in ((float(p), r) for p in args.pitches.split(",") for r in range(1, args.repeat + 1)):
        runs = [("serial", {"max_workers": 1}), (f"pool_{nw}", {"max_workers": nw})]
        runs += [(name, {"scheduler": client}) for name, (client, _) in clients.items()]
        walls, tables = {}, {}
        print(f"repeat: {rep} of {args.repeat} (pitch {pitch:g} m; the runs of a repeat follow each other)")
        if rep > 1:  # the machine's ceiling again, just before this repeat's runs
            one, many = _cpu_share(1), _cpu_share(nw)
            print(f"ceiling_ratio: {many / one:.2f} (repeat {rep}; load {_load()})")
        ceiling = many / one
        for name, how in runs:
            tag = f"pitch_{pitch:g}m_{name}"
            evaluating, tail = [0.0], [0.0]
            real, real_finish = engine._evaluate, search._finish
            if name == "serial":  # the time spent evaluating trials (the rest is the serial fraction)
                def timed(problem, group, _real=real):
                    t0 = time.perf_counter()
                    out = _real(problem, group)
                    evaluating[0] += time.perf_counter() - t0
                    return out

                engine._evaluate = timed

            def finish(*a, _real=real_finish, **k):  # the tail: the exact rebuild of the best, the trim
                t0 = time.perf_counter()
                try:
                    return _real(*a, **k)
                finally:
                    tail[0] = time.perf_counter() - t0

            search._finish = finish
            client = clients[name][0] if name in clients else None
            w0 = sum(client.run(_worker_cpu).values()) if client is not None else 0.0
            t0 = _thread_cpu(client) if client is not None else 0.0
            load0 = _load()
            t, c = time.perf_counter(), _cpu()
            try:
                res = search_guides(domain, target, pitch, demo.tube(), demo.material(), trials=args.trials, **how,
                                    **kw)
            finally:
                engine._evaluate, search._finish = real, real_finish
            dt, dc = time.perf_counter() - t, _cpu() - c
            wc = sum(client.run(_worker_cpu).values()) - w0 if client is not None else 0.0
            tc = _thread_cpu(client) - t0 if client is not None else 0.0
            walls[name], tables[name] = dt, res.table
            print(f"{tag}_load_before_after: {load0} -> {_load()}")
            print(f"{tag}_wall: {dt:.2f} s")
            print(f"{tag}_trials: {res.nfev} trials ({res.n_feasible} feasible)")
            print(f"{tag}_rate: {res.nfev / dt:.1f} trials/s")
            print(f"{tag}_cpu: {dc + wc:.2f} s (this process and the workers)")
            print(f"{tag}_cpu_per_trial: {1e3 * (dc + wc) / max(res.nfev, 1):.2f} ms")
            if client is not None:
                print(f"{tag}_worker_cpu_per_trial: {1e3 * tc / max(res.nfev, 1):.2f} ms in the trial threads, "
                      f"{1e3 * (wc - tc) / max(res.nfev, 1):.2f} ms in the workers' other threads (event loop, "
                      "profiler, heartbeats)")
            if name == "serial":
                print(f"{tag}_serial_fraction: {100 * (dt - evaluating[0]) / dt:.2f} % "
                      f"({dt - evaluating[0]:.2f} s outside the trial evaluation)")
            print(f"{tag}_tail: {tail[0]:.3f} s after the last trial (the exact rebuild of the best guides, "
                  f"their net and metrics, and the trim{'' if name == 'serial' else '; the rebuild starts ahead'})")
            if res.x is not None:
                print(f"{tag}_chosen_trial: {res.x['trial']}")
            if name != "serial":
                ratio = walls["serial"] / dt
                ratios.setdefault((pitch, name), []).append(ratio)
                of_ceiling.setdefault((pitch, name), []).append(ratio / ceiling)
                print(f"ratio: {ratio:.2f} (pitch {pitch:g} m, serial wall / {name} wall; efficiency "
                      f"{100 * ratio / nw:.0f} % of {nw} workers; target >= 1.7)")
                print(f"{tag}_same_table_as_serial: {_same(tables['serial'], res.table)}")
    for (pitch, name), rs in ratios.items():
        print(f"ratio_pitch_{pitch:g}m_{name}: median {statistics.median(rs):.2f}, best {max(rs):.2f}, worst "
              f"{min(rs):.2f} ({len(rs)} repeats; target >= 1.7); median share of the ceiling measured before "
              f"each repeat {100 * statistics.median(of_ceiling[pitch, name]):.0f} %")
    for client, cluster in clients.values():
        client.close()
        cluster.close()
    print(f"load_average_end: {_load()}")


if __name__ == "__main__":
    main()
