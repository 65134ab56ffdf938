"""``flexvehicle montecarlo``: dispersed flights in turbulence, the probability of divergence."""

from __future__ import annotations

import json
import sys

COMMAND = "montecarlo"
HELP = "Monte Carlo flights with dispersions and turbulence: probability of divergence, influence of each input"
ORDER = 35


def register(parser) -> None:
    parser.add_argument("config", metavar="CONFIG", help="Monte Carlo configuration (JSON; see docs/manual/montecarlo.md)")
    parser.add_argument("--runs", type=int, required=True, metavar="N", help="number of runs")
    parser.add_argument("--seed", type=int, default=0, metavar="S",
                        help="master seed (default 0): run i draws from SeedSequence(S).spawn(N)[i]")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=None, metavar="K",
                       help="local worker processes (default: one per core; 1 = serial)")
    where.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="run on a Dask distributed cluster, e.g. tcp://10.0.0.5:8786 (pip install .[dask])")
    parser.add_argument("--out", default="results/montecarlo", metavar="DIR",
                        help="output folder (default results/montecarlo); rerunning with the same "
                             "configuration and seed resumes there")
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    parser.set_defaults(handler=run)


def run(args) -> int:
    from ..errors import InputError
    from ..montecarlo import _json_ready, format_summary, load_config, run_montecarlo
    from ..signals import Terminated

    if args.runs < 1:
        raise InputError(f"--runs {args.runs}: must be >= 1")
    if args.seed < 0:
        raise InputError(f"--seed {args.seed}: must be >= 0")
    if args.workers is not None and args.workers < 1:
        raise InputError(f"--workers {args.workers}: must be >= 1")
    config = load_config(args.config)
    client = None
    if args.scheduler is not None:
        try:
            from dask.distributed import Client
        except ImportError:
            raise InputError("--scheduler needs dask.distributed: pip install .[dask]") from None
        try:
            client = Client(args.scheduler, timeout=30)
        except (OSError, TimeoutError, ValueError) as error:
            raise InputError(f"--scheduler {args.scheduler}: cannot connect: {error}") from None
    try:
        try:
            result = run_montecarlo(config, args.runs, args.out, seed=args.seed, workers=args.workers, client=client,
                                    progress=not args.json, plots=not args.no_plots)
        except (KeyboardInterrupt, Terminated):
            print(f"flexvehicle montecarlo: the finished runs are kept in {args.out}/runs.csv; "
                  "rerun the same command to resume", file=sys.stderr)
            raise
    finally:
        if client is not None:
            client.close()
    if args.json:
        print(json.dumps(_json_ready(result.summary), indent=2))
    else:
        print(format_summary(result.summary, config.description))
        if result.resumed:
            print(f"({result.resumed} runs were already in {args.out}, {result.computed} flown now)")
        print(f"results in {args.out}: {', '.join(result.files)}", file=sys.stderr)
    return 0
