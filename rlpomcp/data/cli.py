"""``rlpomcp data fetch|ingest|list|stats|verify|review|servers``: build, inspect and check the glider corpus.

Every subcommand takes ``--store DIR`` (default ``$RLPOMCP_STORE``, else ``<root>/corpus``: the command's
``--root``, else the current directory). Nothing heavy is imported until a subcommand runs.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import Counter
from dataclasses import fields
from pathlib import Path
from typing import Any

from rlpomcp import cliflags
from rlpomcp.errors import FetchError, UsageError

SERVER_NAMES = ("ioos-gliders", "secoora", "cencoos")


def _store_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--store",
        type=Path,
        default=None,
        help="corpus store directory (default $RLPOMCP_STORE, else ROOT/corpus)",
    )


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``data`` and its subcommands."""
    data = sub.add_parser("data", help="fetch, ingest, list, check and review the glider corpus")
    dsub = data.add_subparsers(dest="data_command", required=True, parser_class=type(data))

    p = dsub.add_parser("fetch", help="pull glider datasets from an ERDDAP server into the store")
    p.add_argument("--server", required=True, help=f"{', '.join(SERVER_NAMES)} or an ERDDAP URL")
    p.add_argument("--start", default=None, help="first day (default the paper's 2005-01-01)")
    p.add_argument("--end", default=None, help="last day (default the paper's 2020-07-25)")
    p.add_argument("--bbox", default=None, help="WEST,SOUTH,EAST,NORTH in degrees")
    p.add_argument(
        "--variables",
        default="temperature,salinity,conductivity",
        help="sensor variables wanted (time, position and depth or pressure always come)",
    )
    p.add_argument("--dataset", action="append", default=None, help="fetch this dataset id (repeatable)")
    p.add_argument("--search", default=None, help="full-text catalogue search (presets choose one)")
    cliflags.workers(p, default=4, help="datasets fetched at once")
    p.add_argument("--timeout", type=float, default=120.0, help="read timeout per request, s (default 120)")
    p.add_argument("--connect-timeout", type=float, default=10.0, help="connect timeout, s (default 10)")
    p.add_argument("--retries", type=int, default=3, help="retries on 5xx/connection errors (default 3)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    _store_arg(p)
    p.set_defaults(func=cmd_fetch)

    p = dsub.add_parser(
        "ingest",
        help="add local glider files (any netCDF layout, ERDDAP .csvp/.csv, CSV, Slocum .sbd/.tbd/.dbd/.ebd/"
        ".dcd/.ecd or DBD_ASC, SeaExplorer logs)",
    )
    p.add_argument(
        "paths",
        nargs="+",
        type=Path,
        help="files, or folders of one deployment's files (sub-folders included; its Slocum or SeaExplorer "
        "logs are read together as one deployment)",
    )
    p.add_argument(
        "--cache",
        type=Path,
        default=None,
        metavar="DIR",
        help="folder of the Slocum sensor-list cache files (.cac); default: the files' folder, or a cac/ "
        "or cache/ folder in it or beside it",
    )
    p.add_argument("--replace", action="store_true", help="overwrite a dataset whose id already exists")
    p.add_argument("--append", action="store_true", help="merge into the existing dataset (more dives)")
    p.add_argument(
        "--as",
        dest="as_id",
        default=None,
        metavar="NEW_ID",
        help="land under this dataset id (letters, digits, '_', '-', '.'; not starting with '.'; at most 64)",
    )
    p.add_argument(
        "--columns",
        default=None,
        metavar="NAME=COLUMN,...",
        help="plain CSV column map, e.g. time=t,latitude=lat,longitude=lon,depth=z,temperature=T",
    )
    p.add_argument(
        "--held-out",
        choices=("yes", "no"),
        default=None,
        help="pin a new dataset's side of the split (default: the id-hash rule decides)",
    )
    _store_arg(p)
    p.set_defaults(func=cmd_ingest)

    p = dsub.add_parser("servers", help="list the ERDDAP server presets of `data fetch --server`")
    cliflags.json_output(p)
    p.set_defaults(func=cmd_servers)

    listings = (
        ("list", cmd_list, "print every dataset of the corpus"),
        ("stats", cmd_stats, "print corpus totals: datasets, rows, sensors, dates, split"),
    )
    for name, func, what in listings:
        p = dsub.add_parser(name, help=what)
        cliflags.json_output(p)
        _store_arg(p)
        p.set_defaults(func=func)

    p = dsub.add_parser(
        "verify",
        help="re-hash the files against the manifest and name leftovers of unfinished writes (exit 1 if any)",
    )
    p.add_argument(
        "--repair",
        action="store_true",
        help="delete the leftovers of unfinished writes (a parquet no manifest entry names, files left in "
        ".tmp/ by a process that is gone); a file that differs from the manifest is only reported",
    )
    _store_arg(p)
    p.set_defaults(func=cmd_verify)

    p = dsub.add_parser("review", help="re-judge the corpus and draw a contact sheet of kept/rejected tracks")
    cliflags.out(p, help="contact sheet PNG to write (none if omitted)")
    p.add_argument(
        "--reject",
        action="append",
        default=[],
        metavar="ID[:REASON]",
        help="add a dataset to the reject list (repeatable)",
    )
    p.add_argument("--accept", action="append", default=[], metavar="ID", help="take an id off the list")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="change a quality threshold (e.g. max_time_gap_h=6); recorded in the manifest",
    )
    _store_arg(p)
    p.set_defaults(func=cmd_review)


def _open(args: argparse.Namespace, *, embedded: bool = True):  # noqa: ANN202 - lazy types
    from rlpomcp.data.corpus import ensure_default_corpus
    from rlpomcp.data.store import CorpusStore, default_store_path

    store = CorpusStore(args.store or default_store_path())
    if embedded:
        ensure_default_corpus(store)
    return store


def _bbox(text: str | None):  # noqa: ANN202
    from rlpomcp.data.erddap import BBox

    if text is None:
        return None
    try:
        w, s, e, n = (float(v) for v in text.split(","))
    except ValueError as err:
        raise UsageError(f"--bbox wants WEST,SOUTH,EAST,NORTH in degrees, got {text!r}") from err
    if not (-180 <= w <= 180 and -180 <= e <= 180 and -90 <= s < n <= 90):
        raise UsageError(f"--bbox {text!r}: want longitudes in [-180, 180], latitudes in [-90, 90], S < N")
    return BBox(w, s, e, n)


def cmd_fetch(args: argparse.Namespace) -> int:
    """Fetch a server's glider datasets; print what landed and every failure."""
    from rlpomcp.data.corpus import record_split
    from rlpomcp.data.erddap import PAPER_END, PAPER_START, SERVER_SEARCH, FetchConfig, fetch_corpus

    cfg = FetchConfig(
        connect_timeout_s=args.connect_timeout,
        read_timeout_s=args.timeout,
        retries=args.retries,
        workers=args.workers,
        progress=not args.no_progress,
    )
    store = _open(args, embedded=False)
    sensors = tuple(v.strip() for v in args.variables.split(",") if v.strip())
    report = fetch_corpus(
        args.server,
        store,
        start=args.start or PAPER_START,
        end=args.end or PAPER_END,
        bbox=_bbox(args.bbox),
        sensors=sensors,
        datasets=args.dataset,
        search=args.search or SERVER_SEARCH.get(args.server),
        config=cfg,
    )
    print(
        f"{report.server}: {report.found} datasets found, {len(report.fetched)} fetched "
        f"({report.rows} rows), {len(report.skipped)} already whole, {len(report.failed)} failed"
    )
    if report.fetched:
        record_split(store)
    for failure in report.failed:
        print(f"  failed {failure.dataset_id}: {failure.reason}")
    if report.failed and not report.fetched and not report.skipped:
        raise FetchError(f"no dataset of {report.server} could be fetched; nothing was written")
    if report.failed:
        print("re-run the same command to retry the failed datasets (what is whole is skipped)")
        return 1
    return 0


def cmd_ingest(args: argparse.Namespace) -> int:
    """Add local files to the store; say what each became and its side of the split."""
    from rlpomcp.data.corpus import ingest_paths
    from rlpomcp.data.readers import parse_column_map

    columns = parse_column_map(args.columns) if args.columns else None
    held = None if args.held_out is None else args.held_out == "yes"
    store = _open(args)
    results, failures = ingest_paths(
        store,
        args.paths,
        replace=args.replace,
        as_id=args.as_id,
        append=args.append,
        columns=columns,
        held_out=held,
        cache_dir=args.cache,
    )
    for r in results:
        e, q = r.entry, r.entry.quality
        verdict = "kept" if q.get("kept") else "rejected: " + "; ".join(q.get("reasons", []))
        dropped = ", ".join(f"{k} {v}" for k, v in e.rows_dropped.items() if v) or "none"
        print(
            f"{e.dataset_id}: {r.action}, {e.rows} rows, {', '.join(e.variables)}; {verdict}; "
            f"rows dropped: {dropped}; {r.held_out_line}"
        )
    errors = [f for f in failures if not f.skipped]
    if not results and len(failures) <= 1:  # one bad file: the error line says it all, once
        raise UsageError(
            f"nothing was ingested: {failures[0].reason}"
            if failures
            else "nothing was ingested: no data files given"
        )
    for f in failures:
        what = "partly read" if f.partial else "skipped" if f.skipped else "not ingested"
        print(f"  {what} {f.source}: {f.reason}", file=sys.stderr)
    if not results:
        if errors:
            raise UsageError(f"nothing was ingested: {errors[0].reason}")
        first = failures[0]
        raise UsageError(
            f"nothing was ingested: no readable glider data among {len(failures)} files "
            f"(first: {first.source}: {first.reason})"
        )
    return 1 if errors else 0


def cmd_servers(args: argparse.Namespace) -> int:
    """The ERDDAP presets: name, URL, the catalogue search it applies."""
    from rlpomcp.data.erddap import SERVER_SEARCH, SERVERS

    rows = [{"name": n, "url": u, "search": SERVER_SEARCH.get(n)} for n, u in SERVERS.items()]
    if args.json:
        print(json.dumps(rows, indent=1))
        return 0
    for r in rows:
        print(f"{r['name']:<14} {r['url']:<40} search: {r['search'] or '(whole catalogue)'}")
    print("use one with `rlpomcp data fetch --server NAME`, or give any ERDDAP URL")
    return 0


def _rows(store) -> list[dict[str, Any]]:  # noqa: ANN001
    from rlpomcp.data.corpus import dataset_split
    from rlpomcp.data.quality import read_reject_list
    from rlpomcp.data.review import current_verdict

    split = dataset_split(store, "")
    reject = read_reject_list(store.reject_path)
    out = []
    for e in store.entries():
        v = current_verdict(store, e, reject)
        out.append(
            {
                "dataset_id": e.dataset_id,
                "server": e.server,
                "rows": e.rows,
                "variables": e.variables,
                "time_start": e.time_start,
                "time_end": e.time_end,
                "bbox": e.bbox,
                "kept": v.kept,
                "reasons": v.reasons,
                "split": split.get(e.dataset_id, "-") if v.kept else "-",
                "held_out_why": e.held_out_why,
                "rows_dropped": e.rows_dropped,
            }
        )
    return out


def cmd_list(args: argparse.Namespace) -> int:
    """One line per dataset."""
    store = _open(args)
    rows = _rows(store)
    if args.json:
        print(json.dumps(rows, indent=1))
        return 0
    print(f"{'dataset':<34} {'rows':>8} {'from':<10} {'to':<10} {'split':<5} {'verdict':<8} sensors / server")
    for r in rows:
        verdict = "kept" if r["kept"] else "rejected"
        print(
            f"{r['dataset_id']:<34} {r['rows']:>8} {r['time_start'][:10]:<10} {r['time_end'][:10]:<10} "
            f"{r['split']:<5} {verdict:<8} {','.join(r['variables'])} / {r['server']}"
        )
    print(f"{len(rows)} datasets in {store.root}; split (test = held out, every variable):")
    for r in rows:
        print(f"  {r['dataset_id']}: {r['split']}, {r['held_out_why']}")
    return 0


def cmd_stats(args: argparse.Namespace) -> int:
    """Corpus totals."""
    store = _open(args)
    rows = _rows(store)
    kept = [r for r in rows if r["kept"]]
    from rlpomcp.data.corpus import record_split

    record = record_split(store)  # derived from the entries' sides, the split's one copy
    stats = {
        "store": str(store.root),
        "datasets": len(rows),
        "kept": len(kept),
        "rejected": len(rows) - len(kept),
        "rows": sum(r["rows"] for r in rows),
        "rows_kept": sum(r["rows"] for r in kept),
        "sensors": dict(Counter(v for r in kept for v in r["variables"])),
        "servers": dict(Counter(r["server"] for r in rows)),
        "first": min((r["time_start"] for r in rows), default=""),
        "last": max((r["time_end"] for r in rows), default=""),
        "split": dict(Counter(r["split"] for r in kept)),
        "split_rule": record.get("rule"),
        "split_fingerprint": record.get("fingerprint"),
    }
    if args.json:
        print(json.dumps(stats, indent=1))
        return 0
    for key, value in stats.items():
        print(f"{key:<11} {value}")
    return 0


def cmd_verify(args: argparse.Namespace) -> int:
    """Re-hash; name each file that differs."""
    from rlpomcp.data.store import CorpusStore, default_store_path

    store = CorpusStore(args.store or default_store_path())
    if not store.exists():
        raise UsageError(f"{store.root} has no manifest.json; nothing to verify")
    if args.repair:
        for path, why in store.repair():
            print(f"removed {path.relative_to(store.root)}: {why}")
    problems = store.verify()
    for p in problems:
        print(f"{p.dataset_id}: {p.problem}")
    n = len(store.load_manifest().datasets)
    if problems:
        hint = "" if args.repair else "; `--repair` removes leftovers of unfinished writes"
        print(
            f"{len(problems)} problems in {store.root} ({n} datasets): re-fetch or re-ingest a dataset "
            f"that differs from the manifest{hint}",
            file=sys.stderr,
        )
        return 1
    print(f"{n} datasets verified in {store.root}")
    return 0


def _quality_config(store, settings: list[str]):  # noqa: ANN001, ANN202
    from rlpomcp.data.quality import QualityConfig

    values = dict(store.load_manifest().quality_config)
    known = {f.name: f.type for f in fields(QualityConfig)}
    for item in settings:
        key, sep, raw = item.partition("=")
        if not sep or key not in known:
            raise UsageError(f"--set wants KEY=VALUE with KEY one of {', '.join(known)}, got {item!r}")
        try:
            values[key] = int(raw) if key == "min_rows" else float(raw)
        except ValueError as err:
            raise UsageError(f"--set {key} wants a number, got {raw!r}") from err
    try:
        return QualityConfig(**values)
    except ValueError as err:
        raise UsageError(str(err)) from err


def cmd_review(args: argparse.Namespace) -> int:
    """Edit the reject list, re-judge every dataset, draw the contact sheet (with ``--out``)."""
    from rlpomcp.data.corpus import record_split
    from rlpomcp.data.review import contact_sheet, edit_reject_list, rejudge

    store = _open(args)
    known = set(store.load_manifest().datasets)
    reject = {}
    for item in args.reject:
        ds, _, why = item.partition(":")
        if ds not in known:
            raise UsageError(f"--reject {ds!r}: no such dataset in {store.root} (see `rlpomcp data list`)")
        reject[ds] = why.strip()
    edit_reject_list(store, reject, args.accept)
    manifest = rejudge(store, _quality_config(store, args.set))
    record_split(store)
    if args.out is not None:
        contact_sheet(store, args.out)
    kept = sum(bool(e.quality.get("kept")) for e in manifest.datasets.values())
    sheet = f"; sheet {args.out}" if args.out is not None else ""
    print(f"{kept} kept, {len(manifest.datasets) - kept} rejected{sheet}; reject list {store.reject_path}")
    return 0
