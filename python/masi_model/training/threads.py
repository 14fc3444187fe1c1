"""torch's CPU threads while training: how many cores a process may use, the default thread
count, and the warning when another process starves a run."""

from __future__ import annotations

import os


def usable_cores() -> int:
    """CPU cores this process may run on (its affinity mask where the OS has one)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - macOS, Windows
        return max(1, os.cpu_count() or 1)


def default_threads(cores: int | None = None) -> int:
    """torch CPU threads for training: half the usable cores (at least 1, at most 4).

    torch's threads wait for each other at every operation: when another process takes one of
    the cores, a run with a thread per core stalls. Measured on the 2-core machine with one
    other CPU-bound process running (benches/bench_model.py --threads-study, batch 256, hidden
    64): F^ts 3,327 samples/s at 1 thread vs 702 at 2, F^QTC-6 371 vs 33; with a second busy
    process beside it 1,412 vs 93 and 210 vs 41. Leaving half the cores free avoids the
    collapse; what the second thread would gain on idle cores was not measured (the machine
    was never idle), nor were larger machines: the cap of 4 is a guess, the small network
    scales poorly anyway.

    Args:
        cores: the cores to plan for (default: :func:`usable_cores`).
    """
    n = usable_cores() if cores is None else int(cores)
    if n < 1:
        raise ValueError(f"cores must be >= 1, got {cores!r}")
    return min(4, max(1, n // 2))


def starvation_warning(
    wall_s: float,
    cpu_s: float,
    threads: int,
    *,
    min_share: float = 0.6,
    min_wall_s: float = 1.0,
    cores: int | None = None,
) -> str | None:
    """A one-line warning when a process got much less CPU than its threads could use, else None.

    Args:
        wall_s: wall time of the stretch (e.g. an epoch), seconds.
        cpu_s: CPU time of the process over it (difference of ``time.process_time()``).
        threads: torch threads it ran with.
        min_share: warn below this share of ``threads`` cores' time (cpu_s / (wall_s *
            threads)); a busy run alone gets close to 1.
        min_wall_s: shorter stretches say nothing (too noisy).
        cores: usable cores (default: :func:`usable_cores`); more threads than cores starve
            themselves.
    """
    if threads < 1:
        raise ValueError(f"threads must be >= 1, got {threads!r}")
    if not wall_s >= min_wall_s or cpu_s < 0:
        return None
    share = cpu_s / (wall_s * threads)
    if share >= min_share:
        return None
    n_cores = usable_cores() if cores is None else int(cores)
    whose = "threads'" if threads > 1 else "thread's"
    got = f"this process got {share:.2f} of its {threads} {whose} time"
    if threads > n_cores:
        return (
            f"training is CPU-starved: {got}: {threads} threads on {n_cores} cores; set "
            f"train.num_threads = {default_threads(n_cores)}"
        )
    if threads > 1:
        return (
            f"training is CPU-starved: {got} -- another process shares the cores; set "
            f"train.num_threads = {max(1, threads // 2)} or stop it"
        )
    return (
        f"training is CPU-starved: {got} -- other processes share the cores; stop them or "
        "expect slower epochs"
    )
