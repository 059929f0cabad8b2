"""Dataset-scale runs: one task per sequence (per sequence x class for KITTI), run serially, on a
local process pool, or on a Dask distributed cluster; the engine of ``trackkit batch`` and
``trackkit sweep``.

Guarantees, whatever runs the tasks:

* the outputs are the ones ``trackkit track`` writes serially (same functions, called per task);
* every output file is written atomically (:func:`trackkit._atomic.atomic_write`): a worker that
  dies mid-task leaves no partial file, and its task is run again (a process pool is rebuilt and
  the unfinished tasks resubmitted; Dask reschedules them by itself). A task run twice writes the
  same bytes to the same name, and results are kept by task key: nothing is duplicated;
* a task that fails (bad input, a bug) is reported with its key (the sequence) and does not stop
  or lose the others: :func:`run_tasks` returns every result, failures included.
"""
from __future__ import annotations

import contextlib
import logging
import os
import time
import traceback
import uuid
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ._progress import progress_bar
from .errors import InputError

log = logging.getLogger(__name__)

__all__ = [
    "Task",
    "TaskResult",
    "execute",
    "expand_side_by_side",
    "kitti_class_task",
    "kitti_root_tasks",
    "kitti_side_by_side_task",
    "merge_kitti_classes",
    "mot_sequence_frames",
    "mot_side_by_side_task",
    "mot_task",
    "mot_tasks",
    "run_tasks",
    "side_by_side_tasks",
    "split_groups",
    "write_kitti_sequence",
]


@dataclass(frozen=True)
class Task:
    """One unit of work: ``fn(**kwargs)`` (``fn`` a module-level function, so it pickles)."""

    key: str
    fn: Callable[..., Any]
    kwargs: Mapping[str, Any] = field(default_factory=dict)


@dataclass
class TaskResult:
    key: str
    value: Any = None
    error: str | None = None
    seconds: float = 0.0
    attempts: int = 1
    worker: str = ""

    @property
    def ok(self) -> bool:
        return self.error is None


def execute(task: Task) -> TaskResult:
    """Run one task where it lands; an exception becomes ``TaskResult.error`` (a deterministic
    failure is reported, not retried). Only a dead worker makes the scheduler run a task again."""
    t0 = time.perf_counter()
    worker = f"pid {os.getpid()}"
    try:
        value = task.fn(**dict(task.kwargs))
    except Exception as exc:  # noqa: BLE001 - reported per task, with its key
        msg = str(exc) or type(exc).__name__
        if not isinstance(exc, (InputError, OSError)):
            msg = f"{type(exc).__name__}: {msg}"
            log.debug("task %s failed:\n%s", task.key, traceback.format_exc())
        return TaskResult(task.key, None, msg, time.perf_counter() - t0, worker=worker)
    return TaskResult(task.key, value, None, time.perf_counter() - t0, worker=worker)


# ---------------------------------------------------------------------------------------- runners

def run_tasks(tasks: Sequence[Task], workers: int | None = None, scheduler: str | None = None,
              client: Any = None, progress: bool | None = None, desc: str = "tasks",
              on_result: Callable[[TaskResult], None] | None = None, retries: int = 2) -> dict[str, TaskResult]:
    """Run ``tasks``; return ``{key: TaskResult}`` in task order, failures included.

    ``client`` (a ``distributed.Client``) or ``scheduler`` (``tcp://HOST:PORT``): Dask distributed.
    Else ``workers`` processes (None: one per core, at most one per task); ``workers=1`` runs in
    this process. ``retries``: how many times a task whose worker died is run again (process pool;
    Dask uses its own ``allowed-failures``). ``on_result`` is called as each result arrives.
    """
    keys = [t.key for t in tasks]
    if len(set(keys)) != len(keys):
        raise InputError("task keys must be unique", field="tasks")
    if not tasks:
        return {}
    if client is not None or scheduler:
        done = _run_dask(tasks, client, scheduler, progress, desc, on_result)
    else:
        n = workers if workers is not None else min(len(tasks), os.cpu_count() or 1)
        if n < 1:
            raise InputError(f"--workers must be >= 1, got {n}", field="--workers")
        if n == 1:
            done = {}
            for t in progress_bar(tasks, progress, total=len(tasks), desc=desc, unit="task"):
                done[t.key] = r = execute(t)
                if on_result:
                    on_result(r)
        else:
            done = _run_pool(tasks, min(n, len(tasks)), progress, desc, on_result, retries)
    return {k: done[k] for k in keys}


def _run_pool(tasks, n, progress, desc, on_result, retries) -> dict[str, TaskResult]:
    import multiprocessing as mp
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    ctx = mp.get_context("forkserver")
    with contextlib.suppress(Exception):
        ctx.set_forkserver_preload(["trackkit.batch", "trackkit.trackers"])
    done: dict[str, TaskResult] = {}
    attempts = {t.key: 0 for t in tasks}
    todo = list(tasks)
    bar = _Bar(progress, len(tasks), desc)
    try:
        while todo:
            broken = []
            with ProcessPoolExecutor(max_workers=min(n, len(todo)), mp_context=ctx) as pool:
                futs = {}
                for t in todo:
                    attempts[t.key] += 1
                    futs[pool.submit(execute, t)] = t
                pending = set(futs)
                while pending:
                    finished, pending = wait(pending, return_when=FIRST_COMPLETED)
                    for fut in finished:
                        t = futs[fut]
                        try:
                            r = fut.result()
                        except BrokenProcessPool:
                            broken.append(t)
                            continue
                        except Exception as exc:  # noqa: BLE001 - e.g. a result that does not pickle
                            r = TaskResult(t.key, None, f"{type(exc).__name__}: {exc}")
                        r.attempts = attempts[t.key]
                        done[t.key] = r
                        bar.update()
                        if on_result:
                            on_result(r)
            todo = []
            for t in broken:
                if attempts[t.key] > retries:
                    r = TaskResult(t.key, None, f"worker died {attempts[t.key]} times running it",
                                   attempts=attempts[t.key])
                    done[t.key] = r
                    bar.update()
                    if on_result:
                        on_result(r)
                else:
                    todo.append(t)
            if todo:
                log.warning("a worker died; running %d unfinished task(s) again", len(todo))
    finally:
        bar.close()
    return done


def _run_dask(tasks, client, scheduler, progress, desc, on_result) -> dict[str, TaskResult]:
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise InputError("--scheduler needs Dask distributed: pip install 'trackkit[dist]'",
                         field="--scheduler") from None
    own = client is None
    if own:
        _probe_scheduler(scheduler)
        try:
            client = Client(scheduler, timeout="20s")
        except OSError as exc:
            raise InputError(f"cannot reach the Dask scheduler {scheduler}: {exc}", field="--scheduler") from None
    run = uuid.uuid4().hex[:8]
    done: dict[str, TaskResult] = {}
    bar = _Bar(progress, len(tasks), desc)
    try:
        futs = [client.submit(execute, t, key=f"trackkit-{run}-{i}", pure=False) for i, t in enumerate(tasks)]
        by_key = {f.key: t for f, t in zip(futs, tasks)}
        for fut in as_completed(futs):
            t = by_key[fut.key]
            try:
                r = fut.result()
            except Exception as exc:  # noqa: BLE001 - KilledWorker (died too often), lost scheduler
                r = TaskResult(t.key, None, f"{type(exc).__name__}: {exc}")
            if t.key in done:  # as_completed never repeats a future; belt and braces
                continue
            done[t.key] = r
            bar.update()
            if on_result:
                on_result(r)
    finally:
        bar.close()
        if own:
            client.close()
    return done


def _probe_scheduler(address: str, timeout: float = 5.0) -> None:
    """Fail fast, with one line, when nothing listens at a ``tcp://HOST:PORT`` address."""
    import socket
    from urllib.parse import urlsplit

    if "://" not in address:
        address = f"tcp://{address}"
    parts = urlsplit(address)
    if parts.scheme != "tcp":
        return  # other comms (tls://, ucx://): let distributed handle them
    try:
        host, port = parts.hostname, parts.port
    except ValueError:
        host = port = None
    if not host or not port:
        raise InputError(f"expected tcp://HOST:PORT, got {address!r}", field="--scheduler")
    try:
        socket.create_connection((host, port), timeout=timeout).close()
    except OSError as exc:
        raise InputError(f"cannot reach the Dask scheduler {address}: {exc.strerror or exc}",
                         field="--scheduler") from None


class _Bar:
    def __init__(self, progress, total, desc):
        from ._progress import show_progress

        self._bar = None
        if show_progress(progress):
            from tqdm import tqdm

            self._bar = tqdm(total=total, desc=desc, unit="task", leave=False)

    def update(self) -> None:
        if self._bar is not None:
            self._bar.update(1)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()


def clean_stale_temps(paths: Iterable[str | Path]) -> int:
    """Remove temp files ``.NAME.*.tmp`` that :func:`atomic_write` left for ``paths`` when its
    process was killed (SIGKILL cannot be caught); returns how many were removed."""
    n = 0
    for p in paths:
        p = Path(p)
        if p.parent.is_dir():
            for tmp in p.parent.glob(f".{p.name}.*.tmp"):
                with contextlib.suppress(OSError):
                    tmp.unlink()
                    n += 1
    return n


# ------------------------------------------------------------------------------------- MOT tasks

def mot_task(tracker: str, det: str, out: str, last_frame: int | None = None, settings: Mapping[str, Any] | None = None,
             preset: str | None = None, allow_empty: bool = False, gt: str | None = None,
             gt_length: int | None = None, seq: str = "") -> dict:
    """Track one MOT detection file as ``trackkit track`` does (written atomically to ``out``);
    with ``gt``, also evaluate it (raw per-family results, to combine across sequences). The file is
    validated by one streaming scan (:func:`~trackkit.io.mot.check_mot_scan`, the checks of ``trackkit
    track``) and then tracked frame by frame (:func:`~trackkit.trackers.run.track_mot_stream`)."""
    from .io.mot import check_mot_scan, scan_mot
    from .trackers import make_tracker
    from .trackers.run import track_mot_stream

    tr = make_tracker(tracker, preset=preset, **dict(settings or {}))
    scan = scan_mot(det, "det")
    check_mot_scan(scan, last_frame, allow_empty)
    run = track_mot_stream(tr, det, out, progress=False, last_frame=last_frame, scan=scan)
    value = {"rows": run.rows, "tracks": run.tracks, "out": str(out)}
    if gt is not None:
        from .eval.mot import evaluate_sequence

        value["raw"] = evaluate_sequence(Path(gt), Path(out), num_frames=gt_length, raw=True, name=seq)
    return value


def mot_tasks(root: str | Path, out_dir: str | Path, tracker: str, settings: Mapping[str, Any] | None = None,
              preset: str | None = None, seqs: Sequence[str] | None = None, allow_empty: bool = False,
              key_prefix: str = "") -> list[Task]:
    """One task per sequence with detections under a MOT dataset root (``<OUT>/<SEQ>.txt``)."""
    from .io.mot import find_sequences

    root = Path(root)
    found = {k: v for k, v in find_sequences(root).items() if v.det is not None}
    if seqs:
        missing = [s for s in seqs if s not in found]
        if missing:
            raise InputError(f"no detections for sequence(s) {', '.join(missing)}", path=root)
        found = {k: found[k] for k in seqs}
    if not found:
        raise InputError("no sequences with det.txt or det/det.txt found", path=root)
    return [Task(f"{key_prefix}{seq}", mot_task,
                 {"tracker": tracker, "det": str(sf.det), "out": str(Path(out_dir) / f"{seq}.txt"),
                      "last_frame": sf.length, "settings": dict(settings or {}), "preset": preset,
                      "allow_empty": allow_empty, "seq": seq})
            for seq, sf in found.items()]


# ----------------------------------------------------------------------------------- KITTI tasks

def _read_priors(priors: str | Path | None, seq: str):
    """Sequence ``seq``'s object lists under the priors folder ``priors`` (None: no priors), read
    where the task runs so that only the folder's path travels to the worker. A missing or bad file
    raises the :class:`InputError` ``trackkit track --priors`` raises for it."""
    if priors is None:
        return None
    from .priors.io import read_priors_root

    return read_priors_root(priors, seq)


def kitti_file_task(tracker: str, det: str, out: str, classes: Sequence[str],
                    settings: Mapping[str, str] | None = None, priors: str | None = None) -> dict:
    """One multi-class KITTI detection file, as ``trackkit track --format kitti FOLDER`` tracks it.
    ``priors``: a priors folder; the file's object lists are ``<priors>/<file stem>.csv|json``."""
    from .trackers.kitti_run import track_kitti_detections

    stream = _read_priors(priors, Path(det).stem)
    return {"rows": track_kitti_detections(det, out, tracker, list(classes), settings, stream), "out": out}


def kitti_class_task(tracker: str, root: str, seq: str, cls: str, settings: Mapping[str, str] | None = None,
                     priors: str | None = None) -> list:
    """One class of one KITTI sequence, tracked as :func:`~trackkit.trackers.run3d.track_kitti_root`
    tracks it (same factory, same frame count): ``[Tracks]`` per frame, ids from 1. ``priors``: a
    priors folder (``SEQ.csv`` / ``SEQ.json``, :func:`~trackkit.priors.io.read_priors_root`) whose
    sequence file is read here and given to the tracker (pctrack), as ``trackkit track --priors``."""
    return _track_kitti_class(tracker, root, seq, cls, settings, _read_priors(priors, seq))


def _track_kitti_class(tracker: str, root: str, seq: str, cls: str, settings: Mapping[str, str] | None,
                       stream: Any) -> list:
    """:func:`kitti_class_task` with the object lists already read (``stream``, or None)."""
    from .io.kitti import pointrcnn_path, read_pointrcnn
    from .trackers.kitti_run import _factory
    from .trackers.run3d import _sequence_length, track_kitti_file

    table = read_pointrcnn(pointrcnn_path(root, cls, seq))
    res = track_kitti_file(_factory(tracker, settings)(cls), table, _sequence_length(Path(root), seq, table),
                           priors=stream)
    return [t for _, t in res]


def kitti_root_tasks(root: str | Path, tracker: str, classes: Sequence[str], settings: Mapping[str, str] | None = None,
                     seqs: Sequence[str] | None = None, key_prefix: str = "",
                     priors: str | Path | None = None) -> tuple[list[Task], list[str], list[str]]:
    """Tasks ``SEQ/Class`` of a KITTI root; returns ``(tasks, sequences, classes present)``.
    ``priors``: a priors folder; each task reads its sequence's object lists (:func:`kitti_class_task`)."""
    from .io.kitti import KITTI_CLASSES, kitti_sequences

    root = Path(root)
    for c in classes:
        if c not in KITTI_CLASSES:
            raise InputError(f"unknown KITTI class {c!r}; choose from {', '.join(KITTI_CLASSES)}", field="--classes")
    present = [c for c in classes if (root / f"pointrcnn_{c}").is_dir()]
    if not present:
        raise InputError("no pointrcnn_<Class>/ folders for the classes asked for", path=root)
    seqs = list(seqs) if seqs else kitti_sequences(root)
    if not seqs:
        raise InputError("no sequences found", path=root)
    extra = {} if priors is None else {"priors": str(priors)}
    tasks = [Task(f"{key_prefix}{seq}/{c}", kitti_class_task,
                  {"tracker": tracker, "root": str(root), "seq": seq, "cls": c, "settings": dict(settings or {}),
                   **extra})
             for seq in seqs for c in present]
    return tasks, seqs, present


def merge_kitti_classes(per_class: Sequence[list]) -> list:
    """The per-class results of one sequence (in class order) as one ``[(frame, Tracks)]``, ids
    made unique across classes exactly as :func:`~trackkit.trackers.run3d.track_kitti_root` does."""
    from .core import Tracks
    from .trackers.run3d import _concat

    merged: dict[int, list] = {}
    id_offset = 0
    for frames in per_class:
        top = 0
        for f, t in enumerate(frames):
            if len(t):
                top = max(top, int(t.ids.max()))
                t = Tracks(t.ids + id_offset, t.boxes, t.scores, t.classes, t.states, t.det_index,
                           t.boxes3d, t.velocities)
            merged.setdefault(f, []).append(t)
        id_offset += top
    return [(f, _concat(ts)) for f, ts in sorted(merged.items())]


def write_kitti_sequence(path: str | Path, per_class: Sequence[list]) -> int:
    """Merge and write one sequence's result file atomically; returns the rows written."""
    from .io.kitti import write_kitti_results

    return write_kitti_results(path, merge_kitti_classes(per_class))


# ------------------------------------------------------------------------------- side by side

def split_groups(keys: Sequence[str], weights: Sequence[float], n_groups: int) -> list[list[str]]:
    """``keys`` in at most ``n_groups`` groups of about equal total weight (largest first into the
    lightest group); each group keeps the keys' own order."""
    n_groups = max(1, min(int(n_groups), len(keys)))
    load, members = [0.0] * n_groups, [[] for _ in range(n_groups)]
    for i in sorted(range(len(keys)), key=lambda i: -weights[i]):
        g = load.index(min(load))
        load[g] += weights[i]
        members[g].append(i)
    return [[keys[i] for i in sorted(m)] for m in members if m]


def _file_size(path: str | Path) -> float:
    with contextlib.suppress(OSError):
        return float(Path(path).stat().st_size)
    return 0.0


def mot_sequence_frames(det: str, last_frame: int | None = None, allow_empty: bool = False) -> list:
    """``[(frame, Detections)]`` of every frame ``trackkit track`` tracks for ``det``, after the same
    checks (:func:`~trackkit.io.mot.check_mot_scan`: empty file, sequence length, frame span)."""
    from .io.mot import check_mot_scan, iter_mot_detections, scan_mot

    scan = scan_mot(det, "det")
    check_mot_scan(scan, last_frame, allow_empty)
    return list(iter_mot_detections(scan.path, None, last_frame, scan=scan))


def mot_side_by_side_task(tracker: str, members: Sequence[Mapping[str, Any]], settings: Mapping[str, Any] | None = None,
                          preset: str | None = None, allow_empty: bool = False) -> dict:
    """Several MOT sequences tracked side by side by one tracker
    (:func:`~trackkit.trackers.batched.track_side_by_side`), each result file written atomically
    with the bytes :func:`mot_task` writes for it. ``members``: the :func:`mot_task` arguments of
    each sequence (``key``, ``det``, ``out``, ``last_frame``). Returns ``{"values": {key: value},
    "errors": {key: message}}``: a sequence whose input is bad is reported alone, the others run."""
    import numpy as np

    from .io.mot import write_mot_results
    from .trackers import make_tracker
    from .trackers.batched import track_side_by_side

    tr = make_tracker(tracker, preset=preset, **dict(settings or {}))
    errors: dict[str, str] = {}
    ok: list[tuple[Mapping[str, Any], list]] = []
    for m in members:
        try:
            ok.append((m, mot_sequence_frames(m["det"], m.get("last_frame"), allow_empty)))
        except (InputError, OSError) as exc:
            errors[m["key"]] = str(exc) or type(exc).__name__
    tracks = track_side_by_side(tr, [[d for _, d in frames] for _, frames in ok]) if ok else []
    values = {}
    for (m, frames), per_frame in zip(ok, tracks):
        rows = write_mot_results(m["out"], [(f, t) for (f, _), t in zip(frames, per_frame)])
        ids = np.concatenate([t.ids for t in per_frame]) if per_frame else np.zeros(0, dtype=np.int64)
        values[m["key"]] = {"rows": rows, "tracks": len(np.unique(ids)), "out": str(m["out"])}
    return {"values": values, "errors": errors}


def kitti_side_by_side_task(tracker: str, root: str, seqs: Sequence[str], cls: str, keys: Sequence[str],
                            settings: Mapping[str, str] | None = None) -> dict:
    """One class of several KITTI sequences side by side
    (:func:`~trackkit.trackers.run3d.track_kitti_batched`): per ``keys[i]`` (sequence ``seqs[i]``)
    the ``[Tracks]`` :func:`kitti_class_task` returns for it."""
    from .trackers.kitti_run import _factory
    from .trackers.run3d import track_kitti_batched

    results, _, _ = track_kitti_batched(_factory(tracker, settings), root, list(seqs), cls)
    return {"values": {k: results[s] for k, s in zip(keys, seqs)}, "errors": {}}


def side_by_side_tasks(tasks: Sequence[Task], n_groups: int) -> list[Task]:
    """The :func:`mot_task` / :func:`kitti_class_task` ``tasks`` regrouped: sequences split into at
    most ``n_groups`` groups of about equal detection-file size, each group one task tracking its
    sequences side by side (per KITTI class). Results: :func:`expand_side_by_side`."""
    if not tasks:
        return []
    if any(t.kwargs.get("priors") is not None for t in tasks):
        raise InputError("side-by-side tasks take no priors (pctrack tracks each sequence alone)",
                         field="--side-by-side")
    fns = {t.fn for t in tasks}
    if fns == {mot_task}:
        first = tasks[0].kwargs
        if any(t.kwargs.get("gt") for t in tasks):
            raise InputError("side-by-side tasks do not evaluate (gt)", field="--side-by-side")
        by_key = {t.key: t for t in tasks}
        groups = split_groups(list(by_key), [_file_size(t.kwargs["det"]) for t in tasks], n_groups)
        return [Task(f"side-by-side/{i}", mot_side_by_side_task,
                     {"tracker": first["tracker"], "settings": first["settings"], "preset": first["preset"],
                      "allow_empty": first["allow_empty"],
                      "members": [{"key": k, "det": by_key[k].kwargs["det"], "out": by_key[k].kwargs["out"],
                                   "last_frame": by_key[k].kwargs["last_frame"]} for k in g]})
                for i, g in enumerate(groups)]
    if fns == {kitti_class_task}:
        from .io.kitti import pointrcnn_path

        out = []
        for cls in dict.fromkeys(t.kwargs["cls"] for t in tasks):
            mine = {t.key: t for t in tasks if t.kwargs["cls"] == cls}
            first = next(iter(mine.values())).kwargs
            sizes = [_file_size(pointrcnn_path(t.kwargs["root"], cls, t.kwargs["seq"])) for t in mine.values()]
            for i, g in enumerate(split_groups(list(mine), sizes, n_groups)):
                out.append(Task(f"side-by-side/{i}/{cls}", kitti_side_by_side_task,
                                {"tracker": first["tracker"], "root": first["root"], "cls": cls, "keys": g,
                                 "seqs": [mine[k].kwargs["seq"] for k in g], "settings": first["settings"]}))
        return out
    raise InputError("side-by-side runs take MOT roots and KITTI roots with pointrcnn_<Class>/ folders",
                     field="--side-by-side")


def expand_side_by_side(tasks: Sequence[Task], results: Mapping[str, TaskResult]) -> dict[str, TaskResult]:
    """Per original task key, the :class:`TaskResult` of its sequence from the group results of
    :func:`side_by_side_tasks` (a failed group fails each of its sequences with its message)."""
    out: dict[str, TaskResult] = {}
    for t in tasks:
        r = results[t.key]
        keys = [m["key"] for m in t.kwargs["members"]] if "members" in t.kwargs else list(t.kwargs["keys"])
        for k in keys:
            if not r.ok:
                out[k] = TaskResult(k, None, r.error, r.seconds, r.attempts, r.worker)
            elif k in r.value["errors"]:
                out[k] = TaskResult(k, None, r.value["errors"][k], r.seconds, r.attempts, r.worker)
            else:
                out[k] = TaskResult(k, r.value["values"][k], None, r.seconds, r.attempts, r.worker)
    return out


# ----------------------------------------------------------------------------------------- sweeps

MOT_METRICS = ("HOTA", "MOTA", "IDF1")
KITTI_METRICS = ("sAMOTA", "MOTA", "AMOTA")


def parse_metrics(spec: str | Sequence[str] | None, allowed: Sequence[str], default: str) -> list[str]:
    """The metrics of a selection criterion: ``"HOTA"`` or ``"MOTA,IDF1,HOTA"`` (or a list), in
    the order given; None -> ``[default]``. Unknown or repeated metrics raise :class:`InputError`
    (field ``--metric``)."""
    if spec is None:
        return [default]
    items = spec.split(",") if isinstance(spec, str) else list(spec)
    metrics = [str(m).strip() for m in items if str(m).strip()]
    if not metrics:
        raise InputError(f"give a metric or a comma list of them ({', '.join(allowed)})", field="--metric")
    bad = [m for m in metrics if m not in allowed]
    if bad:
        raise InputError(f"metric must be one of {', '.join(allowed)} (or a comma list of them), got "
                         f"{', '.join(map(repr, bad))}", field="--metric")
    if len(set(metrics)) != len(metrics):
        raise InputError(f"metric repeated in {','.join(metrics)!r}", field="--metric")
    return metrics


def criterion_name(metrics: Sequence[str]) -> str:
    """The selection criterion's name in reports and records: the metric itself, or
    ``"mean(MOTA,IDF1,HOTA)"`` for the unweighted mean of several."""
    return metrics[0] if len(metrics) == 1 else f"mean({','.join(metrics)})"


def _mean(values: Sequence[float]) -> float:
    """Unweighted mean; NaN if any value is NaN (a NaN point never wins :func:`_argmax`)."""
    return float(sum(values) / len(values))


def parse_grid(items: Sequence[str] | None) -> list[tuple[str, list[str]]]:
    """``["key=v1,v2", ...]`` -> ``[(key, [v1, v2]), ...]`` (values stay strings, typed by the config)."""
    grid: list[tuple[str, list[str]]] = []
    for item in items or []:
        key, sep, values = item.partition("=")
        key = key.strip()
        vals = [v.strip() for v in values.split(",") if v.strip()]
        if not sep or not key or not vals:
            raise InputError(f"expected key=v1,v2,..., got {item!r}", field="--grid")
        if key in {k for k, _ in grid}:
            raise InputError(f"key {key!r} given twice", field="--grid")
        if len(set(vals)) != len(vals):
            raise InputError(f"repeated value in {item!r}", field="--grid")
        grid.append((key, vals))
    if not grid:
        raise InputError("give at least one --grid key=v1,v2,...", field="--grid")
    return grid


def grid_points(grid: Sequence[tuple[str, Sequence[str]]]) -> list[dict[str, str]]:
    """The cartesian product, first key slowest, in the order given."""
    import itertools

    keys = [k for k, _ in grid]
    return [dict(zip(keys, combo)) for combo in itertools.product(*(v for _, v in grid))]


def point_label(point: Mapping[str, str]) -> str:
    return ",".join(f"{k}={v}" for k, v in point.items())


@dataclass
class SweepResult:
    """Scores of every grid point, the leave-one-sequence-out selection and the chosen point.

    ``metric`` is the selection criterion (:func:`criterion_name`): one metric, or the unweighted
    mean of ``metrics``; with several, ``components[m]`` holds metric ``m``'s own scores of the
    same points, with the criterion's choices (``heldout`` points, ``best``)."""

    tracker: str
    metric: str
    points: list[dict[str, str]]
    sequences: list[str]
    scores: dict[tuple[int, str], float]           # (point, sequence) -> in-sample value
    combined: list[float]                          # point -> value over all sequences
    heldout: dict[str, tuple[int, float]]          # sequence -> (point chosen on the others, value on it)
    cv_estimate: float                             # held-out results combined over the sequences
    best: int                                      # chosen on all sequences (the preset)
    failures: dict[str, str] = field(default_factory=dict)
    seconds: float = 0.0
    classes: dict[str, SweepResult] = field(default_factory=dict)  # KITTI: one selection per class
    metrics: list[str] = field(default_factory=list)               # the criterion's metrics
    components: dict[str, SweepResult] = field(default_factory=dict)  # several metrics: one per metric
    track_means: str | None = None                 # KITTI: the evaluator's KittiConfig.track_means
    others: dict[str, list[float]] = field(default_factory=dict)  # sequence -> every point's score on the others

    @property
    def in_sample(self) -> float:
        return self.combined[self.best]

    def records(self) -> list[dict]:
        """JSON records ``{tracker, point, sequence, metric, value, split}``: ``fit`` for every
        point x sequence (and ``sequence: "ALL"`` over all of them), ``heldout`` for every sequence
        scored with the point chosen on the others (and ``"ALL"``: the cross-validated estimate).
        Each held-out sequence's record also holds ``others_scores``: ``[{point, value}]``, every
        grid point (in grid order) scored on the sequences of ``chosen_on`` -- the fold's choice is
        their argmax, the first in grid order on ties, a null (NaN) value never winning.
        With several metrics: these records for each metric (``metric: "MOTA"``, ...), then for the
        criterion (``metric: "mean(MOTA,IDF1,HOTA)"``, the unweighted mean of the metric values of
        the same point, sequence and split)."""
        if self.classes:
            out = []
            for cls, res in self.classes.items():
                out += [{**r, "class": cls} for r in res.records()]
            return out
        out = []
        for comp in self.components.values():
            out += comp._own_records()
        return out + self._own_records()

    def _own_records(self) -> list[dict]:
        out = []
        for i, p in enumerate(self.points):
            for s in self.sequences:
                out.append({"tracker": self.tracker, "point": p, "sequence": s, "metric": self.metric,
                                "value": self.scores[(i, s)], "split": "fit"})
            out.append({"tracker": self.tracker, "point": p, "sequence": "ALL", "metric": self.metric,
                            "value": self.combined[i], "split": "fit", "chosen": i == self.best})
        for s in self.sequences:
            i, v = self.heldout[s]
            rec = {"tracker": self.tracker, "point": self.points[i], "sequence": s, "metric": self.metric,
                   "value": v, "split": "heldout", "chosen_on": [o for o in self.sequences if o != s]}
            if s in self.others:
                rec["others_scores"] = [{"point": p, "value": x} for p, x in zip(self.points, self.others[s])]
            out.append(rec)
        out.append({"tracker": self.tracker, "point": None, "sequence": "ALL", "metric": self.metric,
                        "value": self.cv_estimate, "split": "heldout"})
        return out


def _argmax(values: Sequence[float]) -> int:
    """Index of the largest value, the first on ties (grid order); NaN never wins."""
    import math

    best, top = 0, -math.inf
    for i, v in enumerate(values):
        if v is not None and not math.isnan(v) and v > top:
            best, top = i, v
    return best


def fold_scores(n_points: int, sequences: Sequence[str],
                score: Callable[[int, Sequence[str]], float]) -> dict[str, list[float]]:
    """``{held-out sequence: [score(point, the other sequences) for every point]}``: what each
    leave-one-sequence-out fold chooses from (recorded so a choice can be audited)."""
    return {s: [score(i, [o for o in sequences if o != s]) for i in range(n_points)] for s in sequences}


def loso_select(points: Sequence[Mapping[str, str]], sequences: Sequence[str],
                score: Callable[[int, Sequence[str]], float],
                score_heldout: Callable[[Mapping[str, int]], float],
                folds: Mapping[str, Sequence[float]] | None = None) -> tuple[dict, float, list[float], int]:
    """Leave-one-sequence-out: for each sequence, the point with the best ``score(point, others)``
    (:func:`_argmax`) is scored on it. Returns ``(heldout {seq: (point, value)}, cv estimate,
    combined, best)``; ``score_heldout({seq: point})`` combines the held-out sequences into the
    estimate. ``folds``: the :func:`fold_scores` of ``score``, if already computed."""
    if len(sequences) < 2:
        raise InputError(f"leave-one-sequence-out needs at least 2 sequences with ground truth, got "
                         f"{len(sequences)}", field="--cv")
    if folds is None:
        folds = fold_scores(len(points), sequences, score)
    heldout: dict[str, tuple[int, float]] = {}
    for s in sequences:
        chosen = _argmax(folds[s])
        heldout[s] = (chosen, score(chosen, [s]))
    combined = [score(i, list(sequences)) for i in range(len(points))]
    estimate = score_heldout({s: heldout[s][0] for s in sequences})
    return heldout, estimate, combined, _argmax(combined)


def _select(tracker: str, metrics: Sequence[str], points: list[dict[str, str]], names: list[str],
            value: Callable[[int, Sequence[str]], Mapping[str, float]],
            heldout_value: Callable[[Mapping[str, int]], Mapping[str, float]]) -> SweepResult:
    """:func:`loso_select` on the criterion of ``metrics`` (the metric, or their unweighted mean).

    ``value(point, sequences)`` gives every metric of a point over a set of sequences (a
    dataset-level score of that set); ``heldout_value({seq: point})`` every metric of the held-out
    choices combined. Each metric is a dataset-level score and the criterion is the mean of those
    scores (not a mean over sequences)."""
    name = criterion_name(metrics)

    def crit(i: int, over: Sequence[str]) -> float:
        v = value(i, over)
        return _mean([float(v[m]) for m in metrics])

    def crit_heldout(chosen: Mapping[str, int]) -> float:
        v = heldout_value(chosen)
        return _mean([float(v[m]) for m in metrics])

    folds = fold_scores(len(points), names, crit) if len(names) >= 2 else None
    heldout, estimate, _, best = loso_select(points, names, crit, crit_heldout, folds)
    chosen = {s: heldout[s][0] for s in names}

    def result(metric: str, score: Callable[[int, Sequence[str]], float], est: float) -> SweepResult:
        # a metric of several: its own scores of the folds, the criterion's choices
        return SweepResult(tracker, metric, points, names,
                           {(i, s): score(i, [s]) for i in range(len(points)) for s in names},
                           [score(i, names) for i in range(len(points))],
                           {s: (chosen[s], score(chosen[s], [s])) for s in names}, est, best,
                           metrics=list(metrics),
                           others=dict(folds) if score is crit else fold_scores(len(points), names, score))

    res = result(name, crit, estimate)
    if len(metrics) > 1:
        held = heldout_value(chosen)
        res.components = {m: result(m, lambda i, over, m=m: float(value(i, over)[m]), float(held[m]))
                          for m in metrics}
    return res


def sweep_mot(root: str | Path, gt_root: str | Path | None, out_dir: str | Path, tracker: str,
              grid: Sequence[tuple[str, Sequence[str]]], metric: str | Sequence[str] = "HOTA",
              settings: Mapping[str, str] | None = None, preset: str | None = None,
              seqs: Sequence[str] | None = None, workers: int | None = None, scheduler: str | None = None,
              client: Any = None, progress: bool | None = None,
              on_result: Callable[[TaskResult], None] | None = None) -> SweepResult:
    """Track every grid point on every sequence that has ground truth (``<OUT>/pNNN/<SEQ>.txt``),
    evaluate each with :func:`trackkit.eval.mot.evaluate_sequence` inside its task, and select by
    leave-one-sequence-out. Sequence-level results are combined the way ``trackkit eval`` combines
    a dataset (TrackEval sums), so every score is a dataset-level score of the sequences it covers.
    ``metric``: one of :data:`MOT_METRICS`, or several (``"MOTA,IDF1,HOTA"`` or a list): the
    criterion is then the unweighted mean of their dataset-level scores."""
    from .eval import engine
    from .io.mot import find_sequences

    metrics = parse_metrics(metric, MOT_METRICS, "HOTA")
    root, out_dir = Path(root), Path(out_dir)
    gt_root = Path(gt_root) if gt_root is not None else root
    if not gt_root.is_dir():
        raise InputError("ground-truth root is not a folder", path=gt_root)
    gts = {k: v for k, v in find_sequences(gt_root).items() if v.gt is not None}
    dets = {k: v for k, v in find_sequences(root).items() if v.det is not None}
    names = list(seqs) if seqs else [s for s in dets if s in gts]
    for s in names:
        if s not in dets:
            raise InputError(f"no detections for sequence {s!r}", path=root)
        if s not in gts:
            raise InputError(f"no ground truth for sequence {s!r}", path=gt_root)
    if not names:
        raise InputError("no sequence has both detections (ROOT) and ground truth (--gt)", path=gt_root)
    points = grid_points(grid)
    base = dict(settings or {})
    for p in points:  # every point builds (unknown keys, unparsable values) before any work
        _check_point(tracker, preset, {**base, **p})
    tasks = []
    for i, p in enumerate(points):
        for s in names:
            tasks.append(Task(f"p{i:03d}/{s}", mot_task, {
                "tracker": tracker, "det": str(dets[s].det), "out": str(out_dir / f"p{i:03d}" / f"{s}.txt"),
                "last_frame": dets[s].length, "settings": {**base, **p}, "preset": preset,
                "gt": str(gts[s].gt), "gt_length": gts[s].length, "seq": s}))
    t0 = time.perf_counter()
    results = run_tasks(tasks, workers=workers, scheduler=scheduler, client=client, progress=progress,
                        desc="sweep", on_result=on_result)
    seconds = time.perf_counter() - t0
    clean_stale_temps(t.kwargs["out"] for t in tasks)
    failures = {k: r.error for k, r in results.items() if not r.ok}
    if failures:
        raise SweepFailed(failures)
    raw = {(i, s): results[f"p{i:03d}/{s}"].value["raw"] for i in range(len(points)) for s in names}

    cache: dict[tuple, dict[str, float]] = {}

    def summary(pairs: Sequence[tuple[int, str]]) -> dict[str, float]:
        key = tuple(pairs)
        if key not in cache:
            res = engine.summary(engine.combine([raw[p] for p in pairs]))
            cache[key] = {m: float(res[m]) for m in metrics}
        return cache[key]

    res = _select(tracker, metrics, points, names, lambda i, over: summary([(i, s) for s in over]),
                  lambda chosen: summary([(chosen[s], s) for s in names]))
    res.seconds = seconds
    return res


class SweepFailed(InputError):
    """Some sweep tasks failed: no selection is made on an incomplete grid."""

    def __init__(self, failures: Mapping[str, str]):
        self.failures = dict(failures)
        first = next(iter(self.failures.items()))
        super().__init__(f"{len(self.failures)} sweep task(s) failed, e.g. {first[0]}: {first[1]}")


def _check_point(tracker: str, preset: str | None, settings: Mapping[str, str]) -> None:
    from .trackers import make_tracker

    try:
        make_tracker(tracker, preset=preset, **settings)
    except InputError as exc:
        raise InputError(f"grid point {point_label(settings)}: {exc}", field="--grid") from None


def typed_settings(tracker: str, preset: str | None, settings: Mapping[str, str]) -> tuple[str, dict]:
    """``(base preset name, {field: typed value})`` for a preset file: the config's own values of
    the keys set (a preset file given as ``preset`` contributes its base and settings)."""
    from .trackers import (
        TRACKERS,
        _load_optional,
        is_preset_file,
        preset_config,
        preset_json_value,
        read_preset_file,
    )
    from .trackers.base import apply_overrides, get_setting, renamed_overrides

    _load_optional()
    name = tracker.partition(":")[0]
    base_name, merged = (preset or "default"), dict(settings)
    if preset is not None and is_preset_file(preset):
        spec = read_preset_file(preset, tracker)
        base_name, merged = spec["base"] or "default", {**spec["settings"], **merged}
    config_cls = TRACKERS[name][1]
    cfg = apply_overrides(preset_config(config_cls, base_name, name), merged)
    merged = renamed_overrides(config_cls, merged)  # deprecated names: the field's current name
    return base_name, {k: preset_json_value(get_setting(cfg, k)) for k in merged}


def _jsonable(v: Any) -> Any:
    from .trackers import preset_json_value

    return preset_json_value(v)


def write_preset(path: str | Path, result: SweepResult, base: str, settings: Mapping[str, Any],
                 extra: Mapping[str, Any] | None = None) -> None:
    """Write the chosen settings as a preset file (:func:`trackkit.trackers.read_preset_file`).
    ``selected_by`` records the criterion (``metric``, and ``metrics`` it averages), with
    several metrics each one's estimates under ``components``, and for KITTI the evaluator's
    ``track_means`` (``"ab3dmot"`` or ``"exact"``, ``--exact-means``)."""
    from ._atomic import write_json
    from .trackers import PRESET_FILE_FORMAT

    write_json(path, {
        "format": PRESET_FILE_FORMAT, "tracker": result.tracker, "base": base, "settings": dict(settings),
        "selected_by": {"metric": result.metric, "metrics": result.metrics or [result.metric], "cv": "loso",
                        "cv_estimate": result.cv_estimate, "in_sample": result.in_sample,
                        **({"components": component_estimates(result)} if result.components else {}),
                        **({"track_means": result.track_means} if result.track_means else {}),
                        "sequences": result.sequences, "point": result.points[result.best], **dict(extra or {})}})


def component_estimates(result: SweepResult) -> dict[str, dict[str, float]]:
    """``{metric: {cv_estimate, in_sample}}`` of a several-metric criterion's metrics."""
    return {m: {"cv_estimate": r.cv_estimate, "in_sample": r.in_sample} for m, r in result.components.items()}


# ----------------------------------------------------------------------------------- KITTI sweep

def kitti_sequence_task(tracker: str, root: str, seq: str, classes: Sequence[str], out: str,
                        settings: Mapping[str, Any] | None = None, priors: str | None = None) -> dict:
    """All classes of one KITTI sequence, merged and written atomically (as ``trackkit track``);
    ``priors``: a priors folder whose sequence file is read once here and given to every class's
    tracker (as ``trackkit track --priors`` does)."""
    stream = _read_priors(priors, seq)
    per_class = [_track_kitti_class(tracker, root, seq, c, settings, stream) for c in classes]
    return {"rows": write_kitti_sequence(out, per_class), "out": out}


def kitti_eval_task(gt_dir: str, pred_dir: str, cls: str, seqs: Sequence[str], metric: str | Sequence[str],
                    per_sequence: bool = False, track_means: str = "ab3dmot") -> dict:
    """``metric`` of class ``cls`` over ``seqs`` (and, with ``per_sequence``, on each alone):
    ``{"ALL": value, SEQ: value}``; with a list of metrics, ``{"ALL": {metric: value}, ...}``.
    ``track_means``: :attr:`trackkit.eval.kitti.KittiConfig.track_means` (``"exact"``: each
    track's mean score computed once instead of AB3DMOT's drifting recomputation, quirk 7)."""
    from .eval.kitti import KittiConfig, evaluate_kitti

    res = evaluate_kitti(gt_dir, pred_dir, classes=cls, seqs=list(seqs), per_sequence=per_sequence,
                         config=KittiConfig(track_means=track_means))

    def pick(v: Mapping[str, Any]) -> Any:
        return float(v[metric]) if isinstance(metric, str) else {m: float(v[m]) for m in metric}

    out = {"ALL": pick(res["combined"][cls])}
    if per_sequence:
        out.update({s: pick(v[cls]) for s, v in res["sequences"].items()})
    return out


def _kitti_settings_for(settings: Mapping[str, Any], cls: str) -> dict[str, Any]:
    """The keys of ``settings`` that apply to ``cls``: keys without a class (``max_age``, ``fusion.gate``)
    and ``cls.key`` (:func:`~trackkit.trackers.kitti_run._key_class`)."""
    from .trackers.kitti_run import _key_class

    return {k: v for k, v in settings.items() if _key_class(k, cls)[0] == cls}


def sweep_kitti(root: str | Path, gt_dir: str | Path | None, out_dir: str | Path, tracker: str,
                grid: Sequence[tuple[str, Sequence[str]]], metric: str | Sequence[str] = "sAMOTA",
                settings: Mapping[str, str] | None = None, preset: str | None = None,
                seqs: Sequence[str] | None = None, classes: Sequence[str] = ("Car", "Pedestrian", "Cyclist"),
                workers: int | None = None, scheduler: str | None = None, client: Any = None,
                progress: bool | None = None, on_result: Callable[[TaskResult], None] | None = None,
                track_means: str = "ab3dmot", priors: str | Path | None = None) -> SweepResult:
    """KITTI: one task per grid point x sequence (all classes, written like ``trackkit track``),
    then the evaluations (:func:`trackkit.eval.kitti.evaluate_kitti`, per class) as tasks too.
    Selection is per class (KITTI presets are per class): ``result.classes[cls]``. sAMOTA does not
    decompose over sequences, so every "others" set is evaluated as a dataset of its own, and the
    cross-validated estimate evaluates a folder holding each sequence's held-out choice.
    ``metric``: one of :data:`KITTI_METRICS` or several (their unweighted mean, as :func:`sweep_mot`).
    ``preset``: a KITTI preset file (:func:`~trackkit.trackers.kitti_run.kitti_preset_settings`)
    whose settings sit under ``settings`` and the grid.
    ``track_means``: every evaluation's :attr:`~trackkit.eval.kitti.KittiConfig.track_means`;
    the default ``"ab3dmot"`` is AB3DMOT's evaluator (its published numbers), ``"exact"`` computes
    each track's mean score once (no drift across recall thresholds, quirk 7 of
    :mod:`trackkit.eval.kitti`), a steadier criterion for Pedestrian / Cyclist.
    ``priors``: a priors folder (``SEQ.csv`` / ``SEQ.json``) for a tracker that takes priors
    (pctrack): every grid point's run of a sequence takes its object lists, as ``trackkit track
    --priors``. Every sequence's file is read once before any tracking (a missing or bad file
    stops the sweep with its ``file:line: field`` error: no selection on an incomplete grid); the
    tasks then read it again where they run (only the path is sent to the workers)."""
    import shutil

    from .eval.kitti import KittiConfig
    from .io.kitti import KITTI_CLASSES, kitti_sequences

    KittiConfig(track_means=track_means)  # validates it before any tracking

    metrics = parse_metrics(metric, KITTI_METRICS, "sAMOTA")
    root, out_dir = Path(root), Path(out_dir)
    gt_dir = Path(gt_dir) if gt_dir is not None else root / "label"
    if not gt_dir.is_dir():
        raise InputError("KITTI label folder not found (--gt)", path=gt_dir)
    for c in classes:
        if c not in KITTI_CLASSES:
            raise InputError(f"unknown KITTI class {c!r}; choose from {', '.join(KITTI_CLASSES)}", field="--classes")
    present = [c for c in classes if (root / f"pointrcnn_{c}").is_dir()]
    if not present:
        raise InputError("no pointrcnn_<Class>/ folders for the classes asked for", path=root)
    labelled = {p.stem for p in gt_dir.glob("*.txt")}
    names = list(seqs) if seqs else [s for s in kitti_sequences(root) if s in labelled]
    for s in names:
        if s not in labelled:
            raise InputError(f"no label file for sequence {s!r}", path=gt_dir)
    if len(names) < 2:
        raise InputError(f"leave-one-sequence-out needs at least 2 labelled sequences, got {len(names)}", path=gt_dir)
    base: dict[str, Any] = dict(settings or {})
    if preset:
        from .trackers.kitti_run import kitti_preset_settings

        base = {**kitti_preset_settings(preset, tracker), **base}
    points = grid_points(grid)
    from .trackers.kitti_run import _factory

    for p in points:
        try:
            make = _factory(tracker, {**base, **p})
            for c in present:
                tr = make(c)
        except InputError as exc:
            raise InputError(f"grid point {point_label(p)}: {exc}", field="--grid") from None
        if priors is not None and not hasattr(tr, "set_priors"):
            raise InputError(f"tracker {tracker!r} takes no priors (use pctrack)", field="--priors")
    extra: dict[str, Any] = {}
    if priors is not None:
        for s in names:  # every object-list file read (validated) before any tracking
            _read_priors(priors, s)
        extra["priors"] = str(priors)
    pdir = [out_dir / f"p{i:03d}" for i in range(len(points))]
    tasks = [Task(f"p{i:03d}/{s}", kitti_sequence_task,
                  {"tracker": tracker, "root": str(root), "seq": s, "classes": present, "out": str(pdir[i] / f"{s}.txt"),
                       "settings": {**base, **p}, **extra})
             for i, p in enumerate(points) for s in names]
    engine = {"workers": workers, "scheduler": scheduler, "client": client, "progress": progress}
    t0 = time.perf_counter()
    results = run_tasks(tasks, desc="sweep", on_result=on_result, **engine)
    clean_stale_temps(t.kwargs["out"] for t in tasks)
    failures = {k: r.error for k, r in results.items() if not r.ok}
    if failures:
        raise SweepFailed(failures)
    # evaluations: every point, class and "others" set; the all-sequences one also gives each alone
    evals = []
    for i in range(len(points)):
        for c in present:
            evals.append(Task(f"eval/p{i:03d}/{c}/ALL", kitti_eval_task,
                              {"gt_dir": str(gt_dir), "pred_dir": str(pdir[i]), "cls": c, "seqs": names,
                                   "metric": list(metrics), "per_sequence": True, "track_means": track_means}))
            for s in names:
                evals.append(Task(f"eval/p{i:03d}/{c}/-{s}", kitti_eval_task,
                                  {"gt_dir": str(gt_dir), "pred_dir": str(pdir[i]), "cls": c,
                                       "seqs": [o for o in names if o != s], "metric": list(metrics),
                                       "track_means": track_means}))
    ev = run_tasks(evals, desc="evaluate", **engine)
    failures = {k: r.error for k, r in ev.items() if not r.ok}
    if failures:
        raise SweepFailed(failures)
    per_class: dict[str, SweepResult] = {}
    for c in present:
        def value(i: int, over: Sequence[str], c=c) -> Mapping[str, float]:
            if len(over) == len(names):
                return ev[f"eval/p{i:03d}/{c}/ALL"].value["ALL"]
            if len(over) == 1:
                return ev[f"eval/p{i:03d}/{c}/ALL"].value[over[0]]
            (left,) = [s for s in names if s not in over]
            return ev[f"eval/p{i:03d}/{c}/-{left}"].value["ALL"]

        held_cache: dict[tuple, Mapping[str, float]] = {}

        def heldout_value(chosen: Mapping[str, int], c=c, held_cache=held_cache) -> Mapping[str, float]:
            key = tuple(chosen[s] for s in names)
            if key not in held_cache:
                cv = out_dir / f"cv_{c}"
                cv.mkdir(parents=True, exist_ok=True)
                for s in names:
                    shutil.copyfile(pdir[chosen[s]] / f"{s}.txt", cv / f"{s}.txt")
                held_cache[key] = kitti_eval_task(str(gt_dir), str(cv), c, names, list(metrics),
                                                  track_means=track_means)["ALL"]
            return held_cache[key]

        per_class[c] = _select(tracker, metrics, points, names, value, heldout_value)
    seconds = time.perf_counter() - t0
    for r in per_class.values():
        r.seconds = seconds
        r.track_means = track_means
    first = per_class[present[0]]
    return SweepResult(tracker, first.metric, points, names, first.scores, first.combined, first.heldout,
                       first.cv_estimate, first.best, seconds=seconds, classes=per_class,
                       metrics=list(metrics), components=first.components, track_means=track_means,
                       others=first.others)
