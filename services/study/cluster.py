"""Studies on a Dask cluster: ``freekick reproduce --scheduler tcp://HOST:PORT`` or ``--scheduler local:N``.

The study process stays where it is (its directory, resume, merge and report are as without
``--scheduler``); :class:`DaskExecutor` sends each run unit (:data:`services.study.reproduce.Unit`)
to a Dask worker as one task, :func:`run_unit`.  The worker runs the unit as one ``freekick train``
child (a batched run for a unit of several trials) in a temporary directory of its own, hosting its own router on
loopback (the embedded topology, linked to nothing) with fresh per-run credentials that the
launcher writes on the worker (common.auth; with ``--tls`` its certificates, common.tls); nothing of a run crosses the network but the task and
its result.  The result is the unit's files (episodes.csv, summary.json, the learner states, the
logs: everything but the credentials and the lock files), as bytes.  The study writes them into
the trials' directories only when every trial of the unit is complete, summary.json of each last,
so a unit that is run again (its worker died, and Dask gave the task to another) never adds a row
twice: a trial directory gets a whole run or none.

``local:N`` starts a ``LocalCluster`` of N worker processes (one thread each) on 127.0.0.1, its
dashboard on a free loopback port when bokeh is installed.  Needs the optional extra
``freekick[cluster]`` (``dask[distributed]``); docs/cluster.md has the deployments (Slurm, PBS,
Kubernetes) and what a worker needs installed.
"""

from __future__ import annotations

import importlib.util
import logging
import os
import re
import shutil
import socket
import subprocess
import sys
import tempfile
import threading
import time
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from common.runtime import UsageError, die_with_parent
from services.run_config import RunConfig

if TYPE_CHECKING:
    from services.study.reproduce import Study, Unit

INSTALL_HINT = "pip install 'freekick[cluster]'"
#: units in flight at once: the cluster's own slots (its workers' threads) decide how many run
SLOTS = 512
#: retries of a unit whose task raised on its worker (a worker that dies is Dask's business:
#: its tasks go to other workers, up to distributed.scheduler.allowed-failures times)
RETRIES = 2
POLL_S = 0.5                 # how often a waiting unit looks at its children, or its future
#: what a trial directory holds that is not returned: the run's credentials (passwords, TLS keys), the writers' locks
SKIP_DIRS = ("auth", "tls")
SKIP_SUFFIXES = (".lock",)
COMMIT_LAST = "summary.json"  # a trial is complete once its summary says so: it is written last

_ADDRESS = re.compile(r"^(tcp|tls)://(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+)(?::(\d{1,5}))?/?$")


@dataclass(frozen=True)
class Scheduler:
    """A ``--scheduler`` value: the address of a running Dask scheduler, or ``local_workers``."""

    text: str
    address: str | None = None
    local_workers: int | None = None


def parse_scheduler(text: str) -> Scheduler:
    """``tcp://HOST[:PORT]`` (or ``tls://``) or ``local:N`` (N >= 1); UsageError naming the flag."""
    usage = "--scheduler must be tcp://HOST:PORT (a running Dask scheduler) or local:N (N worker processes here)"
    if text.startswith("local:"):
        n = text.removeprefix("local:")
        if not n.isdigit():
            raise UsageError(f"{usage}, got {text!r}: N must be a whole number")
        if int(n) < 1:
            raise UsageError(f"{usage}, got {text!r}: N must be at least 1")
        return Scheduler(text, local_workers=int(n))
    m = _ADDRESS.match(text)
    if m is None:
        raise UsageError(f"{usage}, got {text!r}")
    if m.group(3) is not None and not 1 <= int(m.group(3)) <= 65535:
        raise UsageError(f"--scheduler {text!r}: the port must be in 1..65535")
    return Scheduler(text, address=text.rstrip("/"))


def require_dask() -> None:
    """UsageError (one line) when dask.distributed is not installed."""
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise UsageError(f"--scheduler needs dask.distributed, which is not installed here: {INSTALL_HINT}") from None


def check_cluster_flags(scheduler: Scheduler, view: bool, listen: str | None) -> None:
    """Refuse the flags that need the study router here (there is none with ``--scheduler``)."""
    require_dask()
    if view:
        raise UsageError("--view needs the trials on this machine's bus: it does not go with --scheduler")
    if listen is not None:
        raise UsageError("--listen sets the study router, which --scheduler does not use")


# ------------------------------------------------------------------------------------- the worker
@dataclass(frozen=True)
class UnitJob:
    """What a worker needs to run one unit: its trials, their run ids, how their buses are secured."""

    trials: tuple[RunConfig, ...]
    run_ids: tuple[str, ...]
    insecure: bool = False
    tls: bool = False               # the run's bus on mutual TLS (freekick train --tls) instead of usrpwd
    bus_config: str | None = None   # the text of the study's --bus-config (its path is the study machine's)
    timeout_s: float = 3600.0


@dataclass(frozen=True)
class TrialOutput:
    """One trial's run on a worker: how it ended, and its directory's files (relative path -> bytes)."""

    name: str
    ended: str
    files: dict[str, bytes]


@dataclass(frozen=True)
class UnitOutput:
    worker: str
    trials: tuple[TrialOutput, ...]


def run_unit(job: UnitJob) -> UnitOutput:
    """Run ``job``'s unit here (on a Dask worker) as one ``freekick train`` child with its own router
    (a batched run for several trials), and return each trial's files."""
    from services.study.packing import unit_name
    from services.study.reproduce import _stop, train_command

    tmp = Path(tempfile.mkdtemp(prefix="freekick-unit-", dir=_scratch_dir()))
    logs = []
    procs: list[subprocess.Popen] = []
    try:
        bus_config = None
        if job.bus_config is not None:
            (tmp / "bus-config.json5").write_text(job.bus_config)
            bus_config = str(tmp / "bus-config.json5")
        ids = dict(zip((t.name for t in job.trials), job.run_ids, strict=True))
        for trial in job.trials:
            (tmp / trial.name).mkdir()
        log_dir = tmp / unit_name(job.trials)   # a one-trial unit's is its trial's directory
        log_dir.mkdir(exist_ok=True)
        logs.append(open(log_dir / "train.log", "w"))
        cmd = train_command(job.trials, tmp, lambda t: ids[t.name], insecure=job.insecure, bus_config=bus_config,
                            tls=job.tls)
        procs.append(subprocess.Popen(cmd, stdout=logs[-1], stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                      preexec_fn=die_with_parent))
        ended = _wait_all(procs, job.timeout_s)[0]
        logs[-1].close()
        if len(job.trials) > 1:   # each trial takes the batched run's log along (its failure's story)
            for trial in job.trials:
                shutil.copyfile(log_dir / "train.log", tmp / trial.name / "train.log")
        return UnitOutput(worker=_worker_name(), trials=tuple(
            TrialOutput(trial.name, ended, read_tree(tmp / trial.name)) for trial in job.trials))
    finally:
        for p in procs:   # none left but after an error here
            _stop(p)
        for fh in logs:
            fh.close()
        shutil.rmtree(tmp, ignore_errors=True)


def _wait_all(procs: list[subprocess.Popen], timeout_s: float) -> list[str]:
    """Wait for every run, bounded by ``timeout_s``, or until nobody wants the unit any more; how each ended."""
    from services.study.reproduce import _stop

    deadline = time.monotonic() + timeout_s
    why = None
    while any(p.poll() is None for p in procs):
        if time.monotonic() >= deadline:
            why = f"timed out after {timeout_s:.0f} s"
        elif _cancelled():
            why = "cancelled"
        if why is not None:
            for p in procs:
                _stop(p)
            break
        time.sleep(POLL_S)
    return [why or f"exit {p.returncode}" for p in procs]


def _cancelled() -> bool:
    """Whether this worker was told to forget the task that runs here: the study cancelled it (it
    was stopped) or went away (the scheduler releases a client's tasks when it leaves).  Dask cannot
    interrupt a running task; the unit stops its runs itself.  False outside a Dask worker."""
    try:
        from distributed import get_worker

        worker = get_worker()
        task = worker.state.tasks.get(worker.get_current_task())
    except (ImportError, ValueError, KeyError):
        return False
    return task is None or task.state == "cancelled"


def _scratch_dir() -> str | None:
    """The worker's own directory (Dask purges the directories of workers that died), else the default."""
    try:
        from distributed import get_worker

        return get_worker().local_directory
    except (ImportError, ValueError):
        return None


def _worker_name() -> str:
    try:
        from distributed import get_worker

        return f"{get_worker().address} ({socket.gethostname()})"
    except (ImportError, ValueError):
        return socket.gethostname()


def read_tree(root: Path) -> dict[str, bytes]:
    """Every file under ``root`` (relative POSIX path -> bytes), but the credentials and the locks."""
    files: dict[str, bytes] = {}
    for path in sorted(root.rglob("*")):
        rel = path.relative_to(root)
        if not path.is_file() or rel.parts[0] in SKIP_DIRS or path.name.endswith(SKIP_SUFFIXES):
            continue
        files[rel.as_posix()] = path.read_bytes()
    return files


# -------------------------------------------------------------------------------- the study side
def commit_unit(study: Study, unit: Unit, output: UnitOutput) -> dict[str, str]:
    """Write ``output`` into the unit's trial directories, whole, when every trial of it is complete;
    else only its logs (train.log, logs/), to say why.  How each trial ended, as Executor.run_unit."""
    from services.study.reproduce import trial_complete

    got = {t.name: t for t in output.trials}
    staging = study.runs_dir / ".incoming" / uuid.uuid4().hex
    try:
        staged = {}
        for trial in unit:
            if trial.name in got:
                staged[trial.name] = staging / trial.name
                _write_tree(staged[trial.name], got[trial.name].files)
        whole = len(staged) == len(unit) and all(trial_complete(staged[t.name], t.episodes) for t in unit)
        for trial in unit:
            if trial.name in staged:
                _install(staged[trial.name], study.trial_dir(trial), logs_only=not whole)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
        try:
            staging.parent.rmdir()
        except OSError:
            pass
    return {t.name: f"{got[t.name].ended} on {output.worker}" if t.name in got else f"no output from {output.worker}"
            for t in unit}


def _write_tree(root: Path, files: dict[str, bytes]) -> None:
    for rel, data in files.items():
        path = root / rel
        if ".." in Path(rel).parts or Path(rel).is_absolute():
            raise ValueError(f"a unit's output names a file outside its trial: {rel!r}")
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(data)


def _install(src: Path, dest: Path, logs_only: bool) -> None:
    """Move the files of ``src`` into ``dest`` (each by an atomic rename), summary.json last."""
    paths = sorted((p for p in src.rglob("*") if p.is_file()), key=lambda p: (p.name == COMMIT_LAST, str(p)))
    for path in paths:
        rel = path.relative_to(src)
        if logs_only and not (rel.parts[0] == "logs" or rel.as_posix() == "train.log"):
            continue
        target = dest / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        os.replace(path, target)


class DaskExecutor:
    """Runs each unit as one task on a Dask cluster (:func:`run_unit`) and commits its files here."""

    def __init__(self, client: Any, study: Study, insecure: bool, bus_config_text: str | None) -> None:
        self.client, self.study = client, study
        self.insecure, self.bus_config_text = insecure, bus_config_text
        self.slots = SLOTS
        self.stopping = threading.Event()
        self._stopped_remote = False
        self.lock = threading.Lock()
        self.futures: dict[str, Any] = {}

    def job(self, unit: Unit) -> UnitJob:
        return UnitJob(trials=tuple(unit), run_ids=tuple(self.study.run_id(t) for t in unit), insecure=self.insecure,
                       tls=self.study.cfg.tls, bus_config=self.bus_config_text,
                       timeout_s=self.study.cfg.trial_timeout_s)

    def run_unit(self, unit: Unit) -> dict[str, str]:
        from distributed import CancelledError, KilledWorker

        names = "+".join(t.name for t in unit)
        key = f"freekick-{names}-{uuid.uuid4().hex[:8]}"
        future = self.client.submit(run_unit, self.job(unit), key=key, pure=False, retries=RETRIES)
        with self.lock:
            self.futures[key] = future
        try:
            while not future.done():
                if self.stopping.is_set():
                    self._stop_remote()
                    return {t.name: "stopped" for t in unit}
                time.sleep(POLL_S)
            try:
                output = future.result()
            except KilledWorker as exc:
                return {t.name: f"its task lost every worker it ran on ({exc})" for t in unit}
            except CancelledError:
                return {t.name: "cancelled" for t in unit}
            except Exception as exc:   # the task raised on its worker, RETRIES times over
                return {t.name: f"failed on a worker: {type(exc).__name__}: {exc}" for t in unit}
            return commit_unit(self.study, unit, output)
        finally:
            with self.lock:
                self.futures.pop(key, None)
            future.release()

    def stop(self) -> None:
        """Called from a signal handler: the units' threads tell the cluster (no network here)."""
        self.stopping.set()

    def _stop_remote(self) -> None:
        """Cancel every unit: the queued ones never start, the running ones stop their runs (_cancelled)."""
        with self.lock:
            if self._stopped_remote:
                return
            self._stopped_remote = True
            futures = list(self.futures.values())
        try:
            self.client.cancel(futures)
        except Exception as exc:   # the scheduler gone: nothing left to stop there
            logging.getLogger("reproduce").warning("could not stop the units on the cluster: %s", exc)


@contextmanager
def dask_executor(scheduler: Scheduler, study: Study, insecure: bool, bus_config: str | None) -> Iterator[DaskExecutor]:
    """A Dask client (and the LocalCluster of ``local:N``) and the :class:`DaskExecutor` on it."""
    require_dask()
    from distributed import Client, LocalCluster

    # dask's own logging says INFO on every worker joining or leaving: follow this command's level
    logging.getLogger("distributed").setLevel(max(logging.getLogger().getEffectiveLevel(), logging.WARNING))
    text = None
    if bus_config:
        try:
            text = Path(bus_config).read_text()
        except OSError as exc:
            raise UsageError(f"cannot read --bus-config {bus_config}: {exc.strerror or exc}") from None
    cluster = None
    try:
        if scheduler.local_workers is not None:
            dashboard = "127.0.0.1:0" if importlib.util.find_spec("bokeh") else None
            cluster = LocalCluster(n_workers=scheduler.local_workers, threads_per_worker=1, processes=True,
                                   host="127.0.0.1", scheduler_port=0, dashboard_address=dashboard,
                                   memory_limit=0, silence_logs=logging.ERROR)
            client = Client(cluster)
        else:
            try:
                client = Client(scheduler.address)
            except (OSError, TimeoutError) as exc:
                raise UsageError(f"cannot reach the Dask scheduler at {scheduler.address}: {exc}") from None
        try:
            workers = len(client.scheduler_info().get("workers", {}))
            where = f" (dashboard {client.dashboard_link})" if _has_dashboard(client) else ""
            print(f"[reproduce] Dask scheduler {client.scheduler.address}, {workers} workers now{where}",
                  file=sys.stderr, flush=True)
            yield DaskExecutor(client, study, insecure, text)
        finally:
            client.close()
    finally:
        if cluster is not None:
            cluster.close()


def _has_dashboard(client: Any) -> bool:
    try:
        return bool(client.scheduler_info().get("services", {}).get("dashboard"))
    except Exception:
        return False
