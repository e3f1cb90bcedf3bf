"""Where trials run: one after the other in this process, in local worker processes, or on a Ray cluster.

A job is the keyword arguments of a trial function (for `trials.run_trial` a picklable dict: the checked
tree, the seed, the blackboard overrides, the backend options, the rate and time limit; every job has a
"seed"). `run_jobs` yields `(index, result)` as trials finish, in any order; every trial is seeded, so
where it ran does not change its result.

A trial that raises is handed to `on_error(job, error)`, whose return value stands for its result (the
evaluation goes on); without `on_error` it ends the run with TrialCrashed naming the trial's seed, as does a
worker that dies (a segfault, the out-of-memory killer). Ctrl-C (KeyboardInterrupt) stops the local
workers before it propagates and cancels the Ray tasks.
"""

from __future__ import annotations

import multiprocessing
import signal
import traceback
from collections.abc import Callable, Iterator
from multiprocessing.connection import wait

from bt_runtime.util.errors import EXIT_FAILURE, UserError

STOP_GRACE_S = 5.0  # a stopped worker's trial halts its tree (the arm stops) within this, or it is killed


class TrialCrashed(UserError):
    """A trial that could not run to a result: its worker died or it raised."""

    exit_code = EXIT_FAILURE


def run_jobs(run: Callable, jobs: list[dict], workers: int = 1, ray_address: str | None = None,
             on_error: Callable[[dict, str], object] | None = None) -> Iterator[tuple[int, object]]:
    """`run(**job)` for every job: serially (workers 1), in `workers` local processes, or on the Ray
    cluster at `ray_address` ("local" starts one on this machine); yields (index, result). `run` must be
    a module-level function (it is sent to the workers by name). A job that raises yields
    `on_error(job, error text)` (the traceback, or Ray's account), or without `on_error` raises TrialCrashed."""
    def failed(index: int, where: str, error: str):
        if on_error is None:
            raise TrialCrashed(f"trial seed {jobs[index]['seed']} {where}:\n{error.rstrip()}")
        return index, on_error(jobs[index], error.rstrip())

    if ray_address:
        yield from _on_ray(run, jobs, ray_address, failed)
    elif workers <= 1 or len(jobs) <= 1:
        for index, job in enumerate(jobs):
            try:
                result = run(**job)
            except Exception:  # noqa: BLE001 - the trial's own failure, not the evaluation's
                yield failed(index, "raised", traceback.format_exc())
                continue
            yield index, result
    else:
        yield from _in_processes(run, jobs, workers, failed)


def _serve(run: Callable, conn) -> None:
    """A worker: run the jobs it is sent until its connection closes."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C reaches the whole process group: the parent decides
    while True:
        try:
            index, job = conn.recv()
        except EOFError:
            return
        try:
            conn.send((index, run(**job), None))
        except KeyboardInterrupt:   # stopped by the parent (SIGTERM) or Ctrl-C: it knows
            return
        except Exception:  # noqa: BLE001 - sent to the parent, which names the trial
            conn.send((index, None, traceback.format_exc()))


def _died(process) -> str:
    process.join(STOP_GRACE_S)
    code = process.exitcode
    if code is None:
        return "its worker stopped answering"
    if code < 0:
        return f"its worker process was killed by {signal.Signals(-code).name}"
    return f"its worker process exited with status {code}"


def _in_processes(run: Callable, jobs: list[dict], workers: int, failed: Callable) -> Iterator[tuple[int, object]]:
    # spawn, not fork: a forked child would inherit the parent's threads and GL state half-copied
    ctx = multiprocessing.get_context("spawn")
    queue = list(range(len(jobs)))[::-1]
    running: dict = {}   # connection -> (process, index of the job it runs)
    procs = []
    try:
        for _ in range(min(workers, len(jobs))):
            conn, child = ctx.Pipe()
            process = ctx.Process(target=_serve, args=(run, child), daemon=True, name="eval-worker")
            process.start()
            child.close()
            procs.append((conn, process))
            index = queue.pop()
            conn.send((index, jobs[index]))
            running[conn] = (process, index)
        while running:
            for conn in wait(list(running)):
                process, index = running.pop(conn)
                seed = jobs[index]["seed"]
                try:
                    done, result, error = conn.recv()
                except EOFError:
                    raise TrialCrashed(f"trial seed {seed}: {_died(process)} before it finished") from None
                if queue:
                    nxt = queue.pop()
                    conn.send((nxt, jobs[nxt]))
                    running[conn] = (process, nxt)
                yield failed(done, "raised in its worker", error) if error else (done, result)
    finally:
        for conn, process in procs:
            conn.close()   # an idle worker's recv ends: it exits
            if process.is_alive() and any(p is process for p, _ in running.values()):
                process.terminate()   # SIGTERM: the runner halts the trial's tree, the worker exits
        for _, process in procs:
            process.join(STOP_GRACE_S)
            if process.is_alive():
                process.kill()
                process.join()


def _on_ray(run: Callable, jobs: list[dict], address: str, failed: Callable) -> Iterator[tuple[int, object]]:
    try:
        import ray
    except ImportError:
        raise UserError("--ray needs the ray package: pip install 'bt-runtime[ray]'") from None
    started = not ray.is_initialized()
    if started:
        try:
            ray.init(address=address, log_to_driver=False)
        except (ConnectionError, ValueError, RuntimeError) as exc:
            raise UserError(f"cannot join the Ray cluster at {address}: {exc}") from None
    remote = ray.remote(max_retries=0)(run)
    pending = {remote.remote(**job): index for index, job in enumerate(jobs)}
    try:
        while pending:
            (ref,), _ = ray.wait(list(pending), num_returns=1)
            index = pending.pop(ref)
            try:
                result = ray.get(ref)
            except ray.exceptions.RayError as exc:
                yield failed(index, "failed on the Ray cluster", str(exc))
                continue
            yield index, result
    finally:
        for ref in pending:
            ray.cancel(ref, force=True)
        if started:
            ray.shutdown()
