"""Ray's overhead on one machine, and how many runs per chunk keep it under 5 % on a cluster.

    PYTHONPATH=. python benchmarks/ray_overhead.py [--study maze-lambda] [--runs 40] [--repeats 3]

Prints, from one process (so that a shared machine's load disturbs both alike):

1. the reference: the study's wall time through the local compiled loop (all cores);
2. the same study through ``--backend ray`` on a local Ray instance with as many CPUs, at several
   chunk sizes, as a multiple of the reference (Ray started and its workers warmed beforehand:
   a cluster pays that once, not per study);
3. Ray's per-task overhead: the wall time per task of many empty tasks on all CPUs (throughput), and the
   round trip of one task (latency);
4. the per-run cost of the study's conditions (the runs' thread CPU seconds, from the records), and the
   chunk size at which the per-task overhead is 5 % of a chunk's work: ``runs ≥ overhead / (0.05 · run)``.

Records are compared too: the Ray backend's equal the local loop's bit for bit (CPU seconds aside).
Needs Ray (``pip install 'amrls[ray]'``); ``amrls bench`` does not.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np


def timed(call, repeats: int) -> tuple[float, float, object]:
    times, result = [], None
    for _ in range(repeats):
        started = time.perf_counter()
        result = call()
        times.append(time.perf_counter() - started)
    return min(times), statistics.median(times), result


def same_records(a: dict, b: dict) -> bool:
    for label in a:
        for name, value in vars(a[label]).items():
            if isinstance(value, np.ndarray) and name != "cpu_seconds" and not np.array_equal(value, vars(b[label])[name]):
                return False
    return True


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--study", default="maze-lambda")
    parser.add_argument("--runs", type=int, default=40)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--chunks", default="1,5,10,40", help="chunk sizes to time through Ray")
    args = parser.parse_args()

    import ray

    from amrls.experiments import STUDIES
    from amrls.experiments.chunks import RayBackend

    study = STUDIES[args.study]
    cpus = os.cpu_count() or 1
    print(f"study {args.study}: {study.size} conditions x {args.runs} runs; {cpus} CPUs; the machine may be shared")
    study.run(2, 0, None)  # compile (or load) the kernels in this process
    best, median, local = timed(lambda: study.run(args.runs, 0, None), args.repeats)
    print(f"{'local loop (reference)':<34} {best:8.3f} s   median {median:8.3f} s")

    started = time.perf_counter()
    ray.init(num_cpus=cpus, include_dashboard=False, log_to_driver=False, logging_level="WARNING")
    print(f"{'ray.init (local instance)':<34} {time.perf_counter() - started:8.3f} s   (once per cluster)")
    backend = RayBackend()
    started = time.perf_counter()
    study.run(cpus * 2, 0, None, chunk=1, backend=backend)  # every worker process imports amrls, loads the kernels
    print(f"{'warm-up (workers load the kernels)':<34} {time.perf_counter() - started:8.3f} s   (once per worker)")
    for chunk in (int(c) for c in args.chunks.split(",")):
        best_ray, median_ray, records = timed(lambda: study.run(args.runs, 0, None, chunk=chunk, backend=backend),
                                              args.repeats)
        tasks = study.size * -(-args.runs // chunk)
        print(f"{f'ray, chunk {chunk} ({tasks} tasks)':<34} {best_ray:8.3f} s   median {median_ray:8.3f} s   "
              f"x{best_ray / best:6.2f} of the reference   records equal: {same_records(local, records)}")

    @ray.remote(num_cpus=1)
    def nothing():
        return 0

    ray.get([nothing.remote() for _ in range(cpus * 4)])
    n = 400
    best_many, _, _ = timed(lambda: ray.get([nothing.remote() for _ in range(n)]), args.repeats)
    best_one, _, _ = timed(lambda: ray.get(nothing.remote()), 20)
    per_task = best_many / n * cpus  # CPU seconds of overhead per task, all CPUs busy
    print(f"{'ray empty task, throughput':<34} {1e3 * best_many / n:8.3f} ms per task on {cpus} CPUs "
          f"({1e3 * per_task:.3f} CPU-ms each)")
    print(f"{'ray empty task, round trip':<34} {1e3 * best_one:8.3f} ms")
    run_cpu = float(np.mean([records.cpu_seconds.mean() for records in local.values()]))
    print(f"{'per run (thread CPU, mean)':<34} {1e3 * run_cpu:8.3f} ms")
    for share in (0.05,):
        needed = per_task / (share * run_cpu)
        print(f"runs per chunk for overhead < {share:.0%}: >= {int(np.ceil(needed))} "
              f"(per-task {1e3 * per_task:.2f} CPU-ms / ({share:.0%} x {1e3 * run_cpu:.3f} ms per run))")
    ray.shutdown()


if __name__ == "__main__":
    main()
