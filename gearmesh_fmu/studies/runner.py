"""Common machinery of the studies: options, parallel sweep points with resume, output helpers.

Every study gets the options of :func:`add_common_arguments`::

    --out DIR          result folder (summary.json, CSV/NPZ data, PNGs, points/)
    --quick            a small, fast version of the study (~1 min)
    --workers N        local process pool size, >= 1 (default: os.cpu_count(); 1 = run in this process)
    --scheduler ADDR   run the points on a Dask distributed cluster (``Client(ADDR)``) instead
    --no-progress      no progress bar

:func:`map_points` runs independent sweep points and stores each finished point immediately in
``<out>/points/<key>.json`` (scalars, lists, strings) plus ``<key>.npz`` for NumPy arrays, so an
interrupted sweep keeps its finished points and a rerun computes only the missing ones. A point's
result must be a ``dict``; values that are ``numpy.ndarray`` go to the ``.npz`` file, everything
else to the JSON file (NumPy scalars are converted). The JSON file is written last (atomically),
so its presence marks a complete point.

Ctrl-C (SIGINT) stops a sweep cleanly: worker processes ignore SIGINT and are ended by the main
process, the finished points stay stored, ``<out>/partial.json`` (marked ``"partial": true``: points
done and missing) and ``<out>/partial.csv`` (the finished points' scalar fields) are written and
:class:`StudyInterrupted` (a KeyboardInterrupt) is raised with a one-line message; a later complete
run removes the two files.  Library warnings raised in a point are logged once, by the main process.

The point function ``fn(point, *fn_args)`` must be a module-level function (picklable) for the
process pool and for Dask; results are written by the calling process only, so Dask workers need
no access to the output folder.
"""
from __future__ import annotations

import argparse
import csv
import json
import math
import os
import re
import sys
import time
import traceback
import warnings
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

import numpy as np

POINTS_DIR = "points"


# --------------------------------------------------------------------------- options

def add_common_arguments(parser: argparse.ArgumentParser, default_out: str | None = None) -> None:
    """Add --out, --quick, --workers, --scheduler, --no-progress to a study's parser."""
    g = parser.add_argument_group("common study options")
    g.add_argument("--out", default=default_out,
                   help="result folder (default: results/<study>)")
    g.add_argument("--quick", action="store_true", help="small, fast version of the study")
    g.add_argument("--workers", type=positive_int, default=None,
                   help=f"local worker processes, >= 1 (default: the number of CPUs, {os.cpu_count() or 1} "
                        f"here; 1 = in this process)")
    g.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="Dask distributed scheduler address (e.g. tcp://host:8786); "
                        "points run on that cluster instead of the local pool")
    g.add_argument("--no-progress", dest="no_progress", action="store_true",
                   help="no progress bar")


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid value {text!r}: expected an integer >= 1") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"invalid value {v}: expected an integer >= 1")
    return v


def out_dir(args, study: str | None = None) -> Path:
    """The result folder of ``args`` (created); ``results/<study>`` when --out is not given."""
    out = getattr(args, "out", None) or f"results/{study or 'study'}"
    p = Path(out)
    p.mkdir(parents=True, exist_ok=True)
    return p


def default_args(**kw) -> argparse.Namespace:
    """A Namespace with the common options' defaults (for calling study ``run`` from Python)."""
    d = dict(out=None, quick=False, workers=None, scheduler=None, no_progress=False)
    d.update(kw)
    return argparse.Namespace(**d)


# --------------------------------------------------------------------------- JSON helpers

def to_jsonable(x: Any) -> Any:
    """Convert NumPy scalars/arrays, Paths, tuples; NaN/inf become None (strict JSON)."""
    if isinstance(x, dict):
        return {str(k): to_jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [to_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return to_jsonable(x.tolist())
    if isinstance(x, (np.bool_, bool)):
        return bool(x)
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (np.floating, float)):
        v = float(x)
        return v if math.isfinite(v) else None
    if isinstance(x, Path):
        return str(x)
    return x


def _write_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + f".tmp{os.getpid()}")
    tmp.write_text(text)
    os.replace(tmp, path)


def write_json(path, obj) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    _write_atomic(path, json.dumps(to_jsonable(obj), indent=2, sort_keys=False))
    return path


def read_json(path):
    return json.loads(Path(path).read_text())


def write_summary(out, summary: dict) -> Path:
    """Write ``<out>/summary.json``; ``summary`` should carry a ``"study"`` field (for ``gearmesh plot``)."""
    if "study" not in summary:
        warnings.warn("summary without a 'study' field: 'gearmesh plot' cannot dispatch on it")
    return write_json(Path(out) / "summary.json", summary)


def read_summary(result_dir) -> dict:
    return read_json(Path(result_dir) / "summary.json")


def write_csv(path, rows, columns: Sequence[str] | None = None) -> Path:
    """Write a CSV from a list of dicts (rows) or a dict of equal-length columns."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if isinstance(rows, dict):
        cols = list(columns or rows.keys())
        n = len(next(iter(rows.values()))) if rows else 0
        rows = [{c: rows[c][i] for c in cols} for i in range(n)]
    else:
        rows = list(rows)
        cols = list(columns or (rows[0].keys() if rows else []))
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=cols, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({c: _csv_value(r.get(c)) for c in cols})
    return path


def _csv_value(v):
    if isinstance(v, (np.floating, float)):
        v = float(v)
        return repr(v) if math.isfinite(v) else ""
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, (np.bool_,)):
        return bool(v)
    return "" if v is None else v


def read_csv(path) -> list[dict]:
    """Read a CSV written by :func:`write_csv`; numeric fields become float (empty -> nan)."""
    out = []
    with Path(path).open(newline="") as fh:
        for r in csv.DictReader(fh):
            d = {}
            for k, v in r.items():
                if v == "":
                    d[k] = float("nan")
                    continue
                try:
                    d[k] = float(v)
                except ValueError:
                    d[k] = {"True": True, "False": False}.get(v, v)
            out.append(d)
    return out


# --------------------------------------------------------------------------- plotting helpers

def figure(*args, **kw):
    """``plt.subplots`` on the Agg backend (no display needed)."""
    import matplotlib
    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt
    return plt.subplots(*args, **kw)


def save_figure(fig, path, dpi: int = 120, rect=None) -> Path:
    """Save (tight layout within ``rect`` = (left, bottom, right, top) figure fractions, default
    the whole figure) and close."""
    import matplotlib.pyplot as plt
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout(rect=rect)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


# --------------------------------------------------------------------------- point storage

_SAFE = re.compile(r"[^A-Za-z0-9_.=+-]+")


def safe_key(s: Any) -> str:
    """A file-name-safe version of a key."""
    k = _SAFE.sub("_", str(s)).strip("._")
    return k[:150] or "point"


def point_paths(out, key: str) -> tuple[Path, Path]:
    d = Path(out) / POINTS_DIR
    return d / f"{key}.json", d / f"{key}.npz"


def store_point(out, key: str, result: dict, point: Any = None) -> Path:
    """Store one point's result (arrays -> .npz, the rest -> .json, JSON last)."""
    if not isinstance(result, dict):
        result = {"value": result}
    jpath, npath = point_paths(out, key)
    jpath.parent.mkdir(parents=True, exist_ok=True)
    arrays = {k: v for k, v in result.items() if isinstance(v, np.ndarray)}
    rest = {k: v for k, v in result.items() if not isinstance(v, np.ndarray)}
    if arrays:
        tmp = npath.with_name(npath.stem + f".tmp{os.getpid()}.npz")
        np.savez_compressed(tmp, **arrays)
        os.replace(tmp, npath)
    elif npath.exists():
        npath.unlink()
    meta = {"key": key, "point": point, "arrays": sorted(arrays), "result": rest}
    _write_atomic(jpath, json.dumps(to_jsonable(meta), indent=1))
    return jpath


def load_point(out, key: str) -> dict | None:
    """A stored point's result (arrays restored), or None when it is not (completely) stored."""
    jpath, npath = point_paths(out, key)
    if not jpath.exists():
        return None
    try:
        meta = json.loads(jpath.read_text())
    except (OSError, json.JSONDecodeError):
        return None
    res = dict(meta.get("result", {}))
    names = meta.get("arrays", [])
    if names:
        if not npath.exists():
            return None
        try:
            with np.load(npath) as z:
                for n in names:
                    res[n] = z[n]
        except (OSError, KeyError, ValueError):
            return None
    return res


def stored_keys(out) -> list[str]:
    d = Path(out) / POINTS_DIR
    return sorted(p.stem for p in d.glob("*.json")) if d.exists() else []


# --------------------------------------------------------------------------- map_points

class PointError(RuntimeError):
    pass


class StudyInterrupted(KeyboardInterrupt):
    """Ctrl-C during :func:`map_points`: the finished points are stored; ``message`` says where."""

    def __init__(self, message: str, done: int, total: int, out=None):
        super().__init__(message)
        self.message, self.done, self.total, self.out = message, done, total, out


PARTIAL_JSON = "partial.json"
PARTIAL_CSV = "partial.csv"


def _call(fn, point, fn_args):
    """Run one point; returns (result, library warning messages) -- the messages are logged once
    by the calling process (worker processes would each print them)."""
    from ..log import capture
    with warnings.catch_warnings(), capture() as messages:
        warnings.simplefilter("ignore")
        res = fn(point, *fn_args)
    return res, list(messages)


def _worker_init():
    """Worker processes ignore Ctrl-C: the main process stops the sweep and ends them."""
    import signal
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _end_pool(ex) -> None:
    """Stop a process pool now: cancel the queued points and end the running workers, then wait
    for the pool's manager thread: left running, it closes its wake-up pipe while the interpreter's
    exit hook of concurrent.futures writes to it (unlocked in Python 3.11), which printed an
    "Exception ignored" traceback after a Ctrl-C now and then."""
    procs = list((getattr(ex, "_processes", None) or {}).values())  # private, but the only handles
    manager = getattr(ex, "_executor_manager_thread", None)
    ex.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        try:
            p.terminate()
        except Exception:  # noqa: BLE001
            pass
    for p in procs:
        try:
            p.join(timeout=5)
        except Exception:  # noqa: BLE001
            pass
    if manager is not None:
        manager.join(timeout=10)


def _scalars(d: Any, prefix: str = "") -> dict:
    """Flat scalar fields of a point or result (for the partial CSV)."""
    out = {}
    if isinstance(d, dict):
        for k, v in d.items():
            if isinstance(v, dict):
                out.update(_scalars(v, f"{prefix}{k}."))
            elif isinstance(v, (str, bool, int, float, np.integer, np.floating, np.bool_)) or v is None:
                out[f"{prefix}{k}"] = v
    return out


def write_partial(out, keys, points, results, desc=None) -> tuple[Path, Path]:
    """After an interruption: ``partial.json`` (marked partial: which points are done and which are
    missing) and ``partial.csv`` (the scalar fields of the finished points) in ``out``."""
    out = Path(out)
    done = [i for i, r in enumerate(results) if r is not None]
    rows = []
    for i in done:
        row = {"key": keys[i]}
        row.update(_scalars(points[i], "point."))
        row.update(_scalars(results[i]))
        rows.append(row)
    cols = []
    for r in rows:
        cols.extend(c for c in r if c not in cols)
    csv_path = write_csv(out / PARTIAL_CSV, rows, columns=cols or ["key"])
    json_path = write_json(out / PARTIAL_JSON, {
        "partial": True, "study": desc, "points_done": len(done), "points_total": len(keys),
        "done": [keys[i] for i in done], "missing": [k for i, k in enumerate(keys) if results[i] is None],
        "points_dir": str(out / POINTS_DIR),
        "resume": "run the same command again: the stored points are reused"})
    return json_path, csv_path


def clear_partial(out) -> None:
    """Remove the partial.json / partial.csv of an earlier interrupted run (the study completed)."""
    for name in (PARTIAL_JSON, PARTIAL_CSV):
        try:
            (Path(out) / name).unlink()
        except OSError:
            pass


def _progress(total, initial, desc, enabled):
    from tqdm.auto import tqdm
    return tqdm(total=total, initial=initial, desc=desc, disable=not enabled, unit="pt",
                file=sys.stderr, dynamic_ncols=True)


def map_points(fn: Callable, points: Iterable, args=None, key: Callable | None = None, *,
               fn_args: tuple = (), out=None, desc: str | None = None, strict: bool = True,
               log: dict | None = None) -> list:
    """Run ``fn(point, *fn_args)`` for every point in parallel, storing each result as it finishes.

    Parameters
    ----------
    fn : module-level function ``fn(point, *fn_args) -> dict`` (picklable).
    points : the sweep points (anything picklable and JSON-able for the record, e.g. dicts).
    args : the study's argparse Namespace (uses out, workers, scheduler, no_progress); may be None.
    key : ``key(point) -> str``, the point's file name in ``<out>/points/`` (default: its index);
        keys must be unique and should describe the point so that a changed sweep does not reuse
        stale results.
    out : result folder (default: ``args.out``); None disables storage and resume.
    strict : raise :class:`PointError` after all points ran when any point failed (the finished
        points stay stored); with ``strict=False`` a failed point's result is None.
    log : optional dict that receives ``computed`` / ``cached`` / ``failed`` key lists and the
        wall time (for the summary and for tests).

    Returns the results in the order of ``points``.
    """
    points = list(points)
    if out is None and args is not None:
        out = getattr(args, "out", None)
    workers = getattr(args, "workers", None) if args is not None else None
    scheduler = getattr(args, "scheduler", None) if args is not None else None
    progress = not getattr(args, "no_progress", False) if args is not None else False
    if workers is not None and int(workers) < 1:
        raise ValueError(f"workers = {workers!r} is invalid: expected an integer >= 1 (or None: all CPUs)")
    workers = int(workers) if workers else (os.cpu_count() or 1)

    keys = [safe_key(key(p)) if key else f"{i:04d}" for i, p in enumerate(points)]
    if len(set(keys)) != len(keys):
        raise ValueError("map_points: point keys are not unique")

    results: list = [None] * len(points)
    todo = []
    cached = []
    for i, k in enumerate(keys):
        r = load_point(out, k) if out is not None else None
        if r is not None:
            results[i] = r
            cached.append(k)
        else:
            todo.append(i)

    computed, failed = [], {}
    t0 = time.perf_counter()
    bar = _progress(len(points), len(cached), desc, progress)

    from ..output import DeferredInterrupt
    intr = DeferredInterrupt()

    def finish(i, res=None, exc=None):
        intr.deferring = True  # a Ctrl-C while a point is being stored takes effect after it
        try:
            _finish(i, res, exc)
        finally:
            intr.deferring = False
        if intr.requested:
            raise KeyboardInterrupt

    def _finish(i, res=None, exc=None):
        if exc is not None:
            failed[keys[i]] = "".join(traceback.format_exception_only(type(exc), exc)).strip()
            bar.write(f"point {keys[i]} failed: {failed[keys[i]]}")
        else:
            res, messages = res
            from ..log import warn_once
            for m in messages:
                warn_once(m)
            if out is not None:
                store_point(out, keys[i], res, point=points[i])
            results[i] = res if isinstance(res, dict) else {"value": res}
            computed.append(keys[i])
        bar.update(1)

    try:
        intr.__enter__()
        if not todo:
            pass
        elif scheduler:
            from distributed import Client, as_completed as das_completed
            with Client(scheduler) as client:
                futs = {}
                for i in todo:
                    f = client.submit(_call, fn, points[i], fn_args, pure=False, key=f"{keys[i]}-{os.getpid()}-{time.time_ns()}")
                    futs[f] = i
                try:
                    for f in das_completed(list(futs)):
                        i = futs[f]
                        try:
                            finish(i, f.result())
                        except Exception as e:  # noqa: BLE001
                            finish(i, exc=e)
                except KeyboardInterrupt:
                    client.cancel(list(futs))
                    raise
        elif workers <= 1 or len(todo) == 1:
            for i in todo:
                try:
                    finish(i, _call(fn, points[i], fn_args))
                except Exception as e:  # noqa: BLE001
                    finish(i, exc=e)
        else:
            ex = ProcessPoolExecutor(max_workers=min(workers, len(todo)), initializer=_worker_init)
            try:
                futs = {ex.submit(_call, fn, points[i], fn_args): i for i in todo}
                for f in as_completed(futs):
                    i = futs[f]
                    try:
                        finish(i, f.result())
                    except Exception as e:  # noqa: BLE001
                        finish(i, exc=e)
            except KeyboardInterrupt:
                _end_pool(ex)
                raise
            finally:
                ex.shutdown(wait=True)
    except KeyboardInterrupt:
        bar.close()
        n_done = sum(r is not None for r in results)
        where = ""
        if out is not None:
            jpath, cpath = write_partial(out, keys, points, results, desc)
            where = f"; partial results in {Path(out) / POINTS_DIR} (summary {jpath}, {cpath})"
        raise StudyInterrupted(f"interrupted after {n_done} of {len(points)} points{where}; run the "
                               f"same command again to compute only the missing ones",
                               n_done, len(points), out) from None
    finally:
        intr.__exit__(None, None, None)
        bar.close()

    if out is not None:
        clear_partial(out)  # every point ran: an earlier interruption's record is out of date
    if log is not None:
        log.update(computed=computed, cached=cached, failed=failed,
                   wall_time=time.perf_counter() - t0)
    if failed and strict:
        raise PointError(f"{len(failed)} of {len(points)} points failed: "
                         + "; ".join(f"{k}: {v}" for k, v in failed.items()))
    return results
