"""``swerve bench``: every method on random problems, on a Dask cluster; the table and figures."""

from __future__ import annotations

import sys
import time

from swerve.commands import EXIT_RUN_FAILED, BadInput
from swerve.commands.inputs import arm_base, choices_for
from swerve.commands.options import (
    Distinct,
    add_arm_options,
    add_budget_option,
    add_draw_options,
    bounded_int,
)
from swerve.diagrams.variants import METHODS, methods_for


def add_parser(commands) -> None:
    parser = commands.add_parser(
        "bench",
        help="run every method on random problems, on Dask; write the table and figures",
        description=(
            "Draw N single-obstacle problems (seeded; swerve.analysis.bench; --arm says what "
            "is drawn for each arm), run every method "
            "on every problem on a Dask cluster (a LocalCluster of P worker processes, or "
            "--scheduler ADDRESS), and write into DIR: bench.csv (one row per run), summary.md "
            "and summary.csv (each method's success rate with its 95 % interval, collisions, "
            "clearance, peak rate / V_max, settle time; and how many draws each problem took, "
            "the refused ones counted by reason, also in refusals.csv), bench.png and "
            "problem-NNN.toml, each a scenario file that `swerve simulate --scenario` reruns. "
            "A worker that dies has its runs retried; the table is complete or nothing is written."
        ),
    )
    add_draw_options(
        parser, "--problems", "problems", "the same seed gives the same problems and table"
    )
    parser.add_argument(
        "--methods",
        nargs="+",
        action=Distinct,
        choices=METHODS,
        help="which methods, each at most once (default: every one the arm runs; full needs "
        "two joints)",
    )
    add_arm_options(parser)
    parser.add_argument(
        "--workers",
        type=bounded_int("--workers"),
        metavar="P",
        help="worker processes of the local cluster (default: the cores)",
    )
    parser.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="join an existing Dask cluster instead: its scheduler's address, tcp://HOST:PORT "
        "(or tls://, ws://, wss://; e.g. tcp://10.0.0.1:8786), which must answer Dask's "
        "handshake within 10 s (swerve.analysis.bench_cluster.SCHEDULER_TIMEOUT_S)",
    )
    parser.add_argument(
        "--out", default="results/bench", metavar="DIR", help="output folder (default: %(default)s)"
    )
    parser.add_argument("--force", action="store_true", help="replace DIR if Swerve wrote it")
    add_budget_option(parser, "bench")


def _cluster_failures() -> tuple:
    """What dask.distributed raises when its workers, not a run, fail: a task
    whose workers died more than its retries allow, a cancelled future (a
    worker without Swerve installed, a scheduler that went away)."""
    from distributed import KilledWorker
    from distributed.client import FutureCancelledError

    return (KilledWorker, FutureCancelledError)


def run(args) -> int:
    from swerve.analysis.bench import bench_markdown, draws_markdown, summarize_bench, write_bench
    from swerve.analysis.bench_cluster import SchedulerError, check_scheduler_address
    from swerve.analysis.output import check_report_folder, output_lock
    from swerve.commands.failed_runs import save_bench_rows

    scheduler = args.scheduler
    if scheduler is not None:
        try:
            scheduler = check_scheduler_address(scheduler)
        except ValueError as err:
            raise BadInput(f"--scheduler {args.scheduler!r}: {err}") from None
    base = arm_base(args)
    args.methods = choices_for(
        args, "--methods", args.methods, METHODS, methods_for(base),
        "full (the paper's feedback scales) is defined for two joints",
    )  # fmt: skip
    out = check_report_folder(args.out, force=args.force, what=f"--out {args.out}")
    with output_lock(out, f"--out {out}"):
        try:
            drawn, rows, draws = _bench_on_cluster(args, scheduler, base)
        except SchedulerError as err:
            print(f"swerve bench: error: {err}; nothing run or written", file=sys.stderr)
            return EXIT_RUN_FAILED
        except _cluster_failures() as err:  # the cluster's workers, not Swerve
            print(
                f"swerve bench: error: the cluster lost the runs ({type(err).__name__}: {err}); "
                "nothing written",
                file=sys.stderr,
            )
            return EXIT_RUN_FAILED
        try:
            write_bench(out, drawn, rows, force=args.force, draws=draws)
        except Exception:
            # The runs took long: keep them whole even when the report fails.
            try:
                saved = save_bench_rows(rows)
                print(f"swerve bench: the runs are kept in {saved}", file=sys.stderr)
            except Exception as err:  # the report's error is the one to tell
                print(f"swerve bench: the runs could not be kept either: {err}", file=sys.stderr)
            raise
    print(bench_markdown(summarize_bench(rows)))
    print("\n" + draws_markdown(draws))
    print(
        f"swerve bench: wrote {out}/bench.csv, summary.md, refusals.csv, bench.png and the "
        "problems",
        file=sys.stderr,
    )
    return 0


def _bench_on_cluster(args, scheduler, base=None):
    """The problems drawn and the runs' rows, on the cluster (a local one, or
    the scheduler's), with the progress and timing lines on stderr."""
    from swerve.analysis.bench import problems, run_bench
    from swerve.analysis.bench_cluster import bench_client

    progress_open = False  # the progress line, drawn with \r, awaits its newline

    def progress(line: str) -> None:
        nonlocal progress_open
        progress_open = True
        print(f"\r{line}", end="", file=sys.stderr, flush=True)

    try:
        with bench_client(args.workers, scheduler) as client:
            workers = _workers_of(client, scheduler, args)
            started = time.perf_counter()
            draws: list = []
            drawn = problems(args.problems, args.seed, client=client, base=base, draws=draws)
            runs_started = time.perf_counter()
            rows = run_bench(drawn, tuple(args.methods), client, progress=progress)
            print(file=sys.stderr)
            progress_open = False
    except BaseException:
        if progress_open:  # the last line (Ctrl-C's, an error's) on a line of its own
            print(file=sys.stderr, flush=True)
        raise
    total, runs_wall = time.perf_counter() - started, time.perf_counter() - runs_started
    _print_timing(rows, workers, total, runs_wall)
    return drawn, rows, draws


def _workers_of(client, scheduler, args) -> int:
    """How many workers the cluster has, said on stderr with what is drawn on
    them; SchedulerError where it has none."""
    from swerve.analysis.bench_cluster import SchedulerError

    workers = len(client.scheduler_info()["workers"])
    if workers == 0:  # its tasks would wait for a worker until the budget ends
        raise SchedulerError(
            f"the Dask scheduler at {scheduler} has no workers: start some "
            f"(`dask worker {scheduler}`) and run again"
        )
    plural = "" if workers == 1 else "s"
    print(
        f"drawing {args.problems} problems (seed {args.seed}) on {workers} Dask worker{plural}",
        file=sys.stderr,
        flush=True,
    )
    return workers


def _print_timing(rows, workers: int, total: float, runs_wall: float) -> None:
    """The bench's wall time on stderr: the drawing's, the runs', and how busy
    the workers were during the runs."""
    from swerve.analysis.bench import parallel_efficiency

    plural = "" if workers == 1 else "s"
    busy = parallel_efficiency(rows, workers, runs_wall)
    print(
        f"swerve bench: {total:.0f} s on {workers} worker{plural} (drawing the problems "
        f"{total - runs_wall:.0f} s, the {len(rows)} runs {runs_wall:.0f} s, the workers busy "
        f"{100 * busy:.0f} % of it)",
        file=sys.stderr,
    )
