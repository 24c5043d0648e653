"""``hertzfix plan-batch PATH...``: plan every part of a library, in local workers or on
Dask, with summary.csv and summary.json.
"""

from __future__ import annotations

import os
import sys

from hertzfix.app.commands.options import _add_plan_options, _part_cache, plan_settings


def cmd_plan_batch(args) -> int:
    from pathlib import Path

    from hertzfix.app.library import connect, plan_batch, require_distributed
    from hertzfix.app.progress import Progress

    settings = plan_settings(args)
    cache = _part_cache(args)
    if args.scheduler:
        require_distributed()
    out = Path(args.out)
    client = connect(args.scheduler) if args.scheduler else None
    bar = Progress(enabled=False if args.quiet else None)
    # the parts are planned in this process or in local workers, which read the cache the
    # environment names (hertzfix.planners.cache.default_cache)
    env = {k: os.environ.get(k) for k in ("HERTZFIX_NO_CACHE", "HERTZFIX_CACHE_DIR",
                                          "HERTZFIX_CACHE_SIZE_MB")}
    if cache is None:
        os.environ["HERTZFIX_NO_CACHE"] = "1"
    else:
        os.environ.update(HERTZFIX_NO_CACHE="0", HERTZFIX_CACHE_DIR=str(cache.folder),
                          HERTZFIX_CACHE_SIZE_MB=str(cache.max_bytes / 1e6))
    try:
        recs = plan_batch(args.paths, settings, out, client=client, workers=args.workers,
                          progress=bar, units=args.units, force=args.force,
                          html=not args.no_html)
    except KeyboardInterrupt:
        bar.close()
        print(f"hertzfix: interrupted; finished parts are listed in {out / 'summary.csv'}",
              file=sys.stderr)
        return 130
    finally:
        bar.close()
        if client is not None:
            client.close()
        for k, v in env.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    n = {s: sum(r.status == s for r in recs) for s in ("ok", "skipped", "failed")}
    if not args.quiet:
        print(f"{len(recs)} parts: {n['ok']} planned, {n['skipped']} up to date, "
              f"{n['failed']} failed; wrote {out / 'summary.csv'} and summary.json")
    for r in recs:
        if r.status == "failed":
            msg = r.message if r.message.startswith(r.file) else f"{r.file}: {r.message}"
            print(f"  failed: {msg}", file=sys.stderr)
    return 1 if n["failed"] else 0


def add_parser(sub) -> None:
    """Add the subcommand's parser to ``sub`` (argparse subparsers); it runs
    :func:`cmd_plan_batch`."""
    b = sub.add_parser("plan-batch", help="plan every part of a library, on Dask (exit 1 if "
                       "some part failed)")
    b.add_argument("paths", nargs="+", metavar="PATH",
                   help="part files, or folders searched for STL/OBJ/PLY")
    _add_plan_options(b, out_help="output folder: OUT/<part>/plan.json, OUT/summary.csv")
    ex = b.add_mutually_exclusive_group()
    ex.add_argument("--workers", type=int, default=None, metavar="N",
                    help="local worker processes planning parts in parallel (default: the cores; "
                    "1: in-process; no Dask needed)")
    ex.add_argument("--scheduler", default=None, metavar="ADDRESS",
                    help="run on an existing Dask cluster, e.g. tcp://host:8786")
    b.set_defaults(func=cmd_plan_batch)
