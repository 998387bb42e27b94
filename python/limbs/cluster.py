"""Sweeps and the evaluation suite on a Ray cluster (the optional extra ``limbs-arena[ray]``).

Two commands, the same on one machine and on a cluster::

    python -m limbs.cluster sweep sweeps/demo.toml --out models-sweep   # every trial a Ray Tune trial
    python -m limbs.cluster suite --models models --out results         # one Ray task per (model, scenario)

Without ``--address`` (or ``RAY_ADDRESS``) each starts a local Ray instance on this machine;
with one it joins that cluster, as Ray's own tools do. Ray's usage statistics are off.

Every node has this package (``limbs-arena[ray]``), whose ``limbs`` command the trials run
(``$LIMBS_BIN`` names another ``limbs`` binary instead). Nothing assumes a shared
filesystem: the driver reads the sweep's configs and the suite's models and ships their bytes
through Ray; a trial's run folder (its checkpoint after each one is written, the whole folder
at the end) travels back through a store actor on the driver's node, which writes the
``<task>/<method>/seed<k>/`` tree there. A trial that fails (its worker killed, its node
lost) is retried by Tune and resumes from the last checkpoint the store holds with
``limbs train --resume``, which continues a run exactly: a preempted node costs at most one
checkpoint interval. A sweep run again skips the trials whose folders are finished and
resumes the others from the checkpoints it kept (``<out>/.partial/``).
"""

from __future__ import annotations

import argparse
import dataclasses
import io
import itertools
import json
import os
import pathlib
import shutil
import signal
import subprocess
import sys
import tarfile
import tempfile
import time
import uuid
from typing import Any, Dict, List, Optional, Sequence

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - the `ray` extra installs tomli there
    import tomli as tomllib

# Ray's usage statistics would try to reach the network: off before Ray is imported.
os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")

NAMESPACE = "limbs"
METRICS = "metrics.jsonl"
CHECKPOINT = "checkpoint.safetensors"
POLL_S = 0.05


class SweepError(ValueError):
    """A sweep file or option that cannot run: the message names the field and what is valid."""


#: Sweep files and training configs are read within this many bytes (as the Rust side reads
#: configs: 16 MiB), so a path to ``/dev/zero`` or a fifo is an error, not a memory blow-up.
MAX_CONFIG_BYTES = 16 << 20


def read_config_text(path: pathlib.Path, what: str) -> str:
    """The text of a sweep file or config, refused (:class:`SweepError`) past
    :data:`MAX_CONFIG_BYTES`; a missing file raises :class:`FileNotFoundError`."""
    with open(path, "rb") as f:
        data = f.read(MAX_CONFIG_BYTES + 1)
    if len(data) > MAX_CONFIG_BYTES:
        raise SweepError(f"{what} `{path}` holds more than {MAX_CONFIG_BYTES} bytes (16 MiB), the limit for configs")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise SweepError(f"{what} `{path}` is not UTF-8 text ({e})") from None


def limbs_binary(explicit: Optional[str] = None) -> str:
    """The ``limbs`` command on this node: ``explicit``, else ``$LIMBS_BIN``, else the
    package's own ``limbs`` beside this Python (the wheel installs it into the environment's
    ``bin/``, active or not), else ``limbs`` on ``PATH``; an error says how to install it."""
    for candidate in (explicit, os.environ.get("LIMBS_BIN")):
        if candidate:
            if not (os.path.isfile(candidate) and os.access(candidate, os.X_OK)):
                raise FileNotFoundError(f"limbs binary `{candidate}` is not an executable file")
            return candidate
    beside = pathlib.Path(sys.executable).parent / ("limbs.exe" if os.name == "nt" else "limbs")
    if beside.is_file() and os.access(beside, os.X_OK):
        return str(beside)
    found = shutil.which("limbs")
    if found is None:
        raise FileNotFoundError(
            "no `limbs` command on this node: install the package (pip install limbs-arena), "
            "or set LIMBS_BIN to a `limbs` binary"
        )
    return found


# ---------------------------------------------------------------- the sweep file


@dataclasses.dataclass(frozen=True)
class Trial:
    """One training run of a sweep: ``limbs train --config <config> --set ... --seed <seed>``."""

    task: str
    method: str
    seed: int
    overrides: List[str]
    config_text: str
    threads: int
    relpath: str  # where its run folder goes under the output tree

    def as_dict(self) -> Dict[str, Any]:
        return dataclasses.asdict(self)


@dataclasses.dataclass(frozen=True)
class Sweep:
    """A sweep file (TOML)::

        name = "paper"                 # names the Tune experiment
        configs = "../configs"         # <configs>/<task>/<method>.toml; relative to the file
        tasks = ["standup", "locomotion"]
        methods = ["dgn", "monolithic-dynamic"]
        seeds = [0, 1, 2]
        set = ["total_steps=3000000"]  # --set for every trial
        max_failures = 3               # Tune retries of a failed trial
        [grid]                         # --set grids: every combination is a trial
        "ppo.lr" = [3e-4, 1e-4]
        [[variant]]                    # named sets of --set values: each one is a trial
        name = "torque15"              # (and each combination with the grid)
        set = ["env.overrides=['limb.max_torque=15']"]

    Trials land in ``<out>/<task>/<method>/seed<k>/`` (a models tree ``limbs suite`` reads),
    under ``<out>/<variant>/`` with variants and ``<out>/[<variant>,]<key=value,...>/`` with
    a grid.
    """

    name: str
    trials: List[Trial]
    max_failures: int

    @staticmethod
    def load(path: str) -> "Sweep":
        """A sweep file, or a shipped sweep's name (``demo``: ``limbs/sweeps/demo.toml``)."""
        file = pathlib.Path(path)
        if not file.exists() and not file.is_absolute():
            from .shipped import sweeps_dir

            shipped = sweeps_dir() / (path if path.endswith(".toml") else path + ".toml")
            if shipped.is_file():
                file = shipped
        try:
            doc = tomllib.loads(read_config_text(file, "sweep file"))
        except FileNotFoundError:
            raise SweepError(f"sweep file `{path}` does not exist") from None
        except tomllib.TOMLDecodeError as e:
            raise SweepError(f"sweep file `{path}`: not TOML ({e})") from None
        return Sweep.from_dict(doc, base=file.parent, source=path)

    @staticmethod
    def from_dict(doc: Dict[str, Any], base: pathlib.Path = pathlib.Path("."), source: str = "sweep") -> "Sweep":
        known = {"name", "configs", "tasks", "methods", "seeds", "set", "grid", "variant", "max_failures"}
        unknown = sorted(set(doc) - known)
        if unknown:
            raise SweepError(f"{source}: unknown field(s) {unknown}; expected some of {sorted(known)}")

        def strings(field: str, required: bool = True) -> List[str]:
            v = doc.get(field, None if required else [])
            if v is None:
                raise SweepError(f"{source}: `{field}` is missing; expected a list of strings")
            if not (isinstance(v, list) and all(isinstance(x, str) for x in v)) or (required and not v):
                raise SweepError(f"{source}: `{field}` = {v!r}; expected a non-empty list of strings")
            return v

        tasks, methods, fixed = strings("tasks"), strings("methods"), strings("set", required=False)
        seeds = doc.get("seeds", [0])
        if not (isinstance(seeds, list) and seeds and all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in seeds)):
            raise SweepError(f"{source}: `seeds` = {seeds!r}; expected a non-empty list of integers >= 0")
        if len(set(seeds)) != len(seeds):
            raise SweepError(f"{source}: `seeds` = {seeds!r} repeats a seed")
        max_failures = doc.get("max_failures", 3)
        if not (isinstance(max_failures, int) and max_failures >= 0):
            raise SweepError(f"{source}: `max_failures` = {max_failures!r}; expected an integer >= 0")
        for o in fixed:
            if "=" not in o:
                raise SweepError(f"{source}: `set` entry {o!r}; expected KEY=VALUE")
        grid = doc.get("grid", {})
        if not isinstance(grid, dict) or not all(isinstance(v, list) and v for v in grid.values()):
            raise SweepError(f"{source}: `grid` = {grid!r}; expected a table of KEY = [values, ...]")
        configs = base / doc.get("configs", "configs")
        name = doc.get("name", "sweep")
        if not isinstance(name, str) or not name or "/" in name:
            raise SweepError(f"{source}: `name` = {name!r}; expected a non-empty string without `/`")

        variants = doc.get("variant", [])
        ok = isinstance(variants, list) and all(
            isinstance(v, dict)
            and set(v) <= {"name", "set"}
            and isinstance(v.get("name"), str)
            and v["name"]
            and "/" not in v["name"]
            and isinstance(v.get("set", []), list)
            and all(isinstance(o, str) and "=" in o for o in v.get("set", []))
            for v in variants
        )
        if not ok:
            raise SweepError(
                f"{source}: `variant` = {variants!r}; expected [[variant]] tables with a `name` "
                "(no `/`) and a `set` list of KEY=VALUE strings"
            )
        names = [v["name"] for v in variants]
        if len(set(names)) != len(names):
            raise SweepError(f"{source}: `variant` names {names} repeat a name")
        points = [list(zip(grid, combo)) for combo in itertools.product(*grid.values())] or [[]]
        labelled = [(v["name"], list(v.get("set", []))) for v in variants] or [("", [])]
        trials = []
        for (label, variant_set), point, task, method in itertools.product(labelled, points, tasks, methods):
            cfg = configs / task / f"{method}.toml"
            try:
                text = read_config_text(cfg, "config")
            except FileNotFoundError:
                raise SweepError(
                    f"{source}: no config for task `{task}`, method `{method}` ({cfg} does not exist)"
                ) from None
            grid_set = [f"{k}={_toml_value(v)}" for k, v in point]
            overrides = fixed + variant_set + grid_set
            threads = _threads(text, overrides, cfg)
            prefix = ",".join(([label] if label else []) + grid_set)
            for seed in seeds:
                rel = f"{task}/{method}/seed{seed}"
                trials.append(Trial(task, method, seed, overrides, text, threads, f"{prefix}/{rel}" if prefix else rel))
        return Sweep(name=name, trials=trials, max_failures=max_failures)


def _toml_value(v: Any) -> str:
    """A grid value as `--set` takes it (TOML syntax: strings quoted, booleans lower-case)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)
    return repr(v)


def _threads(config_text: str, overrides: Sequence[str], path: pathlib.Path) -> int:
    """The trial's ``env.threads`` (its last override, else its config's, else 1): the CPUs
    it asks Tune for."""
    threads: Any = tomllib.loads(config_text).get("env", {}).get("threads", 1)
    for o in overrides:
        key, _, value = o.partition("=")
        if key.strip() == "env.threads":
            try:
                threads = int(value)
            except ValueError:
                raise SweepError(f"{path}: env.threads={value!r}; expected an integer >= 1") from None
    if not (isinstance(threads, int) and threads >= 1):
        raise SweepError(f"{path}: env.threads = {threads!r}; expected an integer >= 1")
    return threads


# ---------------------------------------------------------------- run folders as bytes


def pack(folder: pathlib.Path, checkpoint_first: bool = True) -> bytes:
    """A run folder as an uncompressed tar (no lock file). The checkpoint is read first and the
    logs after it, each cut after its last complete line, so the snapshot of a folder being
    written is consistent: the trainer writes an update's rows before its checkpoint, and
    ``limbs train --resume`` drops the rows past the checkpoint. Files being written (the
    trainer writes ``X.tmp`` and renames it to ``X``) are left out, and so is one renamed or
    removed between the listing and its reading."""
    files = sorted(p for p in folder.iterdir()
                   if p.is_file() and p.name != ".lock" and not p.name.endswith(".tmp"))
    if checkpoint_first:
        files.sort(key=lambda p: p.name != CHECKPOINT)
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w") as tar:
        for p in files:
            try:
                data, mtime = p.read_bytes(), int(p.stat().st_mtime)
            except FileNotFoundError:
                continue
            if p.suffix in (".jsonl", ".csv", ".log"):
                data = data[: data.rfind(b"\n") + 1]
            info = tarfile.TarInfo(p.name)
            info.size, info.mtime, info.mode = len(data), mtime, 0o644
            tar.addfile(info, io.BytesIO(data))
    return buf.getvalue()


def run_metrics(folder: pathlib.Path) -> List[Dict[str, Any]]:
    """A run folder's ``metrics.jsonl`` rows without ``sps``, its one wall-clock column: what
    two runs of the same config and seed share bit for bit, wherever and however they ran."""
    rows = []
    for line in (pathlib.Path(folder) / METRICS).read_text().splitlines():
        row = json.loads(line)
        row.pop("sps")
        rows.append(row)
    return rows


def unpack(data: bytes, folder: pathlib.Path) -> None:
    """Writes a :func:`pack` snapshot into ``folder`` (created; plain files only)."""
    folder.mkdir(parents=True, exist_ok=True)
    with tarfile.open(fileobj=io.BytesIO(data), mode="r") as tar:
        for m in tar.getmembers():
            if not m.isfile() or "/" in m.name or m.name in ("", ".", ".."):
                raise ValueError(f"a run-folder snapshot holds `{m.name}`, not a plain file")
            (folder / m.name).write_bytes(tar.extractfile(m).read())


def _write_atomically(path: pathlib.Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)


class RunStore:
    """The driver-side end of every trial (a Ray actor pinned to the driver's node, no CPU):
    keeps each trial's latest checkpoint snapshot (on disk, ``<out>/.partial/``, so a sweep
    run again resumes), counts its attempts, and writes finished run folders into the tree."""

    def __init__(self, out: str):
        self.out = pathlib.Path(out)
        self.attempts: Dict[str, int] = {}
        self.nodes: Dict[str, str] = {}
        self.timings: Dict[str, Dict[str, float]] = {}

    def _partial(self, relpath: str) -> pathlib.Path:
        return self.out / ".partial" / f"{relpath}.tar"

    def start(self, relpath: str, node: str):
        """A trial begins (or begins again) on ``node``: its attempt number and its last
        snapshot."""
        self.attempts[relpath] = self.attempts.get(relpath, 0) + 1
        self.nodes[relpath] = node
        self.timings[relpath] = {"started": time.time()}
        p = self._partial(relpath)
        return self.attempts[relpath], (p.read_bytes() if p.exists() else None)

    def checkpoint(self, relpath: str, snapshot: bytes) -> None:
        _write_atomically(self._partial(relpath), snapshot)

    def finish(self, relpath: str, snapshot: bytes, timing: Dict[str, float]) -> None:
        """Writes the finished run folder to ``<out>/<relpath>`` (replacing what was there);
        ``timing``: the trial's own account of its last attempt (seconds, bytes)."""
        dest = self.out / relpath
        staging = dest.with_name(dest.name + ".incoming")
        shutil.rmtree(staging, ignore_errors=True)
        unpack(snapshot, staging)
        shutil.rmtree(dest, ignore_errors=True)
        os.replace(staging, dest)
        self._partial(relpath).unlink(missing_ok=True)
        self.timings[relpath].update(timing, finished=time.time())

    def attempts_of(self):
        """Attempts per trial, the node of each trial's last attempt, and its timings."""
        return dict(self.attempts), dict(self.nodes), dict(self.timings)


# ---------------------------------------------------------------- one trial


def _die_with_parent() -> None:  # pragma: no cover - runs in the child before exec
    """The `limbs train` child is killed when the worker running the trial dies (Linux)."""
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except OSError:
        pass


def _complete_lines(path: pathlib.Path, offset: int):
    """The complete lines of ``path`` from byte ``offset``, and the offset after them."""
    try:
        with open(path, "rb") as f:
            f.seek(offset)
            data = f.read()
    except FileNotFoundError:
        return [], offset
    end = data.rfind(b"\n") + 1
    return data[:end].splitlines(), offset + end


def run_trial(config: Dict[str, Any]) -> None:
    """The Tune trainable: runs one trial's ``limbs train`` on this node, reports every PPO
    update's row of ``metrics.jsonl`` to Tune as it is written, sends each new checkpoint
    and the finished folder to the store."""
    import ray
    from ray import tune

    t = Trial(**config["trial"])
    store = ray.get_actor(config["store"], namespace=NAMESPACE)
    node = ray.get_runtime_context().get_node_id()
    attempt, snapshot = ray.get(store.start.remote(t.relpath, node))
    binary = limbs_binary(config.get("limbs_bin"))
    kill_after = config.get("chaos_kill_after_checkpoints") if attempt == 1 else None
    with tempfile.TemporaryDirectory(prefix="limbs-trial-") as tmp:
        work = pathlib.Path(tmp)
        run = work / "runs" / "run"
        if snapshot is None:
            (work / "config.toml").write_text(t.config_text)
            cmd = [binary, "train", "--config", str(work / "config.toml"), "--seed", str(t.seed)]
            cmd += [a for o in t.overrides for a in ("--set", o)]
            cmd += ["--runs-dir", str(work / "runs"), "--name", "run", "--quiet"]
        else:
            unpack(snapshot, run)
            cmd = [binary, "train", "--resume", str(run), "--quiet"]
        # Rows are reported once each, in global-step order: a resumed run rewrites its log
        # (dropping the rows past its checkpoint, then redoing them exactly), so a log that
        # shrank is read again from its start and the steps already reported are skipped.
        offset, last_step = 0, -1
        log = open(work / "train.out", "wb")
        timing = {"transfer_s": 0.0, "transfer_bytes": 0.0}
        t0 = time.perf_counter()
        proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, cwd=work, preexec_fn=_die_with_parent)
        seen, sent = None, 0
        while True:
            done = proc.poll() is not None
            try:
                if (run / METRICS).stat().st_size < offset:
                    offset = 0
            except FileNotFoundError:
                pass
            rows, offset = _complete_lines(run / METRICS, offset)
            for line in rows:
                row = json.loads(line)
                if row["global_step"] <= last_step:
                    continue
                last_step = row["global_step"]
                row.pop("limbs_by_assembly_size", None)
                tune.report({k: v for k, v in row.items() if v is not None} | {"attempt": attempt})
            try:
                st = (run / CHECKPOINT).stat()
                stamp = (st.st_ino, st.st_mtime_ns, st.st_size)
            except FileNotFoundError:
                stamp = None
            if stamp is not None and stamp != seen and not done:
                seen = stamp
                tt = time.perf_counter()
                snap = pack(run)
                ray.get(store.checkpoint.remote(t.relpath, snap))
                timing["transfer_s"] += time.perf_counter() - tt
                timing["transfer_bytes"] += len(snap)
                sent += 1
                if kill_after is not None and sent >= kill_after:
                    os.kill(os.getpid(), signal.SIGKILL)  # the test of a preempted worker
            if done:
                break
            time.sleep(POLL_S)
        log.close()
        timing["train_s"] = time.perf_counter() - t0
        if proc.returncode != 0:
            tail = (work / "train.out").read_text(errors="replace")[-2000:]
            raise RuntimeError(f"limbs train exited with {proc.returncode} on {t.relpath}:\n{tail}")
        (run / "train.out").write_bytes((work / "train.out").read_bytes())
        tt = time.perf_counter()
        snap = pack(run)
        final = {"final_bytes": float(len(snap))}
        ray.get(store.finish.remote(t.relpath, snap, {**timing, **final, "final_transfer_s": time.perf_counter() - tt}))


# ---------------------------------------------------------------- Ray set-up


def connect(address: Optional[str] = None, num_cpus: Optional[int] = None):
    """``ray.init``: the cluster at ``address`` (or ``RAY_ADDRESS``), else a local instance
    with this machine's CPUs (or ``num_cpus``), no dashboard. Already connected: nothing."""
    import ray

    if ray.is_initialized():
        return
    address = address or os.environ.get("RAY_ADDRESS") or None
    kwargs: Dict[str, Any] = dict(namespace=NAMESPACE, log_to_driver=False)
    if address is None:
        kwargs.update(include_dashboard=False, num_cpus=num_cpus)
    ray.init(address=address, **kwargs)


def _driver_path(limbs_bin: Optional[str]) -> Optional[str]:
    """An explicit binary given on the driver: checked here (so that a typo fails at once, not
    after every trial's retries) and made absolute (workers run in other folders)."""
    if limbs_bin is None:
        return None
    return os.path.abspath(limbs_binary(limbs_bin))


def _on_this_node():
    import ray
    from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

    return NodeAffinitySchedulingStrategy(ray.get_runtime_context().get_node_id(), soft=False)


@dataclasses.dataclass
class SweepResult:
    """What a sweep did: the run folders written, those already finished before it, the
    attempts each trial took (more than 1: retried after a failure), the Ray node id each
    trial's last attempt ran on, each trial's timings (``started`` and ``finished``: the
    store's clock; ``train_s``: its ``limbs train`` process; ``transfer_s`` and
    ``transfer_bytes``: its checkpoints' snapshots; ``final_bytes`` and ``final_transfer_s``:
    its run folder's) and the wall-clock seconds."""

    written: List[str]
    already_finished: List[str]
    attempts: Dict[str, int]
    nodes: Dict[str, str]
    timings: Dict[str, Dict[str, float]]
    wall_s: float


def run_sweep(
    sweep: Sweep,
    out: str,
    address: Optional[str] = None,
    limbs_bin: Optional[str] = None,
    verbose: int = 1,
    chaos_kill_after_checkpoints: Optional[int] = None,
) -> SweepResult:
    """Runs every trial of ``sweep`` not finished in ``out`` yet as a Ray Tune trial asking for
    ``env.threads`` CPUs; returns when all are done (an error if one failed past its retries).

    ``chaos_kill_after_checkpoints``: for tests, each trial's first attempt kills its own
    worker (SIGKILL) after sending that many checkpoints, as a preempted node would.
    """
    import ray
    from ray import tune

    start = time.perf_counter()
    limbs_bin = _driver_path(limbs_bin)
    out_dir = pathlib.Path(out).resolve()
    out_dir.mkdir(parents=True, exist_ok=True)
    todo = [t for t in sweep.trials if not (out_dir / t.relpath / "final.safetensors").exists()]
    finished = [t.relpath for t in sweep.trials if t not in todo]
    connect(address)
    if not todo:
        return SweepResult([], finished, {}, {}, {}, time.perf_counter() - start)
    name = f"limbs-store-{uuid.uuid4().hex[:8]}"
    store = (
        ray.remote(RunStore)
        .options(name=name, namespace=NAMESPACE, num_cpus=0, scheduling_strategy=_on_this_node())
        .remote(str(out_dir))
    )
    ray.get(store.attempts_of.remote())
    trainable = tune.with_resources(
        run_trial, lambda cfg: tune.PlacementGroupFactory([{"CPU": cfg["trial"]["threads"]}])
    )
    space = {
        "trial": tune.grid_search([t.as_dict() for t in todo]),
        "store": name,
        "limbs_bin": limbs_bin,
        "chaos_kill_after_checkpoints": chaos_kill_after_checkpoints,
    }
    with tempfile.TemporaryDirectory(prefix="limbs-tune-") as tune_dir:
        tuner = tune.Tuner(
            trainable,
            param_space=space,
            run_config=tune.RunConfig(
                name=sweep.name,
                storage_path=tune_dir,
                failure_config=tune.FailureConfig(max_failures=sweep.max_failures),
                verbose=verbose,
            ),
        )
        grid = tuner.fit()
    errors = [r.error for r in grid if r.error is not None]
    attempts, nodes, timings = ray.get(store.attempts_of.remote())
    ray.kill(store)
    partial = out_dir / ".partial"
    if partial.exists() and not any(partial.rglob("*.tar")):
        shutil.rmtree(partial)
    if errors:
        raise RuntimeError(f"{len(errors)} trial(s) failed past their retries; the first: {errors[0]}")
    return SweepResult([t.relpath for t in todo], finished, attempts, nodes, timings, time.perf_counter() - start)


# ---------------------------------------------------------------- the sharded suite


def _suite_options(episodes: int, steps: int, seed: int, sampled: bool, limb_sweep: int,
                   weights: str = "final", overrides: Sequence[str] = ()) -> List[str]:
    opts = ["--episodes", str(episodes), "--steps", str(steps), "--seed", str(seed), "--limb-sweep", str(limb_sweep),
            "--weights", weights]
    for o in overrides:
        opts += ["--set", o]
    return opts + (["--sampled"] if sampled else [])


def _evaluate_pair(key: str, model: Dict[str, bytes], options: List[str], limbs_bin: Optional[str]):
    """A Ray task: rebuilds the pair's model folder in a temporary tree on this node and
    evaluates that one pair (``limbs suite --only KEY --cells-out``); returns its cell's file
    name (as ``limbs suite`` names it) and text."""
    binary = limbs_binary(limbs_bin)
    task, method, seed = key.split("/")[:3]
    with tempfile.TemporaryDirectory(prefix="limbs-shard-") as tmp:
        work = pathlib.Path(tmp)
        folder = work / "models" / task / method / seed
        folder.mkdir(parents=True)
        for name, data in model.items():
            (folder / name).write_bytes(data)
        cmd = [binary, "suite", "--models", str(work / "models"), "--out", str(work / "out"), "--jobs", "1"]
        cmd += options + ["--only", key, "--cells-out", str(work / "cells")]
        done = subprocess.run(cmd, capture_output=True, text=True, cwd=work)
        if done.returncode != 0:
            raise RuntimeError(f"`limbs suite --only {key}` failed:\n{done.stderr[-2000:]}")
        (cell,) = (work / "cells").iterdir()
        return cell.name, cell.read_text()


@dataclasses.dataclass
class SuiteShards:
    """What a sharded suite did: pairs evaluated, models skipped, wall-clock seconds."""

    pairs: int
    skipped: List[Dict[str, str]]
    wall_s: float


def run_suite(
    models: str = "models",
    out: str = "results",
    address: Optional[str] = None,
    episodes: int = 50,
    steps: int = 1200,
    seed: int = 1000,
    sampled: bool = False,
    limb_sweep: int = 12,
    limbs_bin: Optional[str] = None,
    weights: str = "final",
    overrides: Sequence[str] = (),
) -> SuiteShards:
    """``limbs suite`` with one Ray task (1 CPU) per (model, scenario) pair: the plan is made
    here (``limbs suite --plan``), each model's ``config.toml`` and weights
    (``<weights>.safetensors``: ``final`` or ``best``) go into Ray's object store once, the cells come back as JSON and the tables are written here
    from them (``--from-cells``), byte-identical to ``limbs suite`` with the same options.
    ``overrides`` (``KEY=VALUE``) are ``limbs suite --set``: on top of every test scenario."""
    import ray

    start = time.perf_counter()
    limbs_bin = _driver_path(limbs_bin)
    binary = limbs_binary(limbs_bin)
    if weights not in ("final", "best"):
        raise ValueError(f"weights is {weights!r}; expected 'final' or 'best'")
    options = _suite_options(episodes, steps, seed, sampled, limb_sweep, weights, overrides)
    base = [binary, "suite", "--models", models, "--out", out] + options
    planned = subprocess.run(base + ["--plan"], capture_output=True, text=True)
    if planned.returncode != 0:
        raise RuntimeError(f"`limbs suite --plan` failed:\n{planned.stderr}")
    plan = json.loads(planned.stdout)
    connect(address)
    refs: Dict[str, Any] = {}
    for p in plan["pairs"]:
        if p["model"] not in refs:
            folder = pathlib.Path(p["model"])
            files = ("config.toml", f"{weights}.safetensors")
            refs[p["model"]] = ray.put({n: (folder / n).read_bytes() for n in files})
    task = ray.remote(num_cpus=1, max_retries=3)(_evaluate_pair)
    futures = {p["key"]: task.remote(p["key"], refs[p["model"]], options, limbs_bin) for p in plan["pairs"]}
    with tempfile.TemporaryDirectory(prefix="limbs-cells-") as cells:
        for ref in futures.values():
            name, text = ray.get(ref)
            pathlib.Path(cells, name).write_text(text)
        merged = subprocess.run(base + ["--from-cells", cells], capture_output=True, text=True)
    if merged.returncode != 0:
        raise RuntimeError(f"`limbs suite --from-cells` failed:\n{merged.stderr}")
    return SuiteShards(len(futures), plan["skipped"], time.perf_counter() - start)


# ---------------------------------------------------------------- command line


def main(argv: Optional[Sequence[str]] = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m limbs.cluster", description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--address", help="Ray cluster to join (default: $RAY_ADDRESS, else a local instance)")
    common.add_argument("--limbs-bin", help="the limbs binary on every node (default: $LIMBS_BIN, else the package's own limbs)")
    sw = sub.add_parser("sweep", parents=[common], help="every trial of a sweep file as a Ray Tune trial")
    sw.add_argument("sweep", help="sweep file (TOML): tasks, methods, seeds, set, grid; or a shipped sweep's name (demo)")
    sw.add_argument("--out", default="models-sweep", help="models tree the run folders are written to")
    su = sub.add_parser("suite", parents=[common], help="limbs suite with one Ray task per (model, scenario) pair")
    su.add_argument("--models", default="models")
    su.add_argument("--out", default="results")
    su.add_argument("--episodes", type=int, default=50)
    su.add_argument("--steps", type=int, default=1200)
    su.add_argument("--seed", type=int, default=1000)
    su.add_argument("--sampled", action="store_true")
    su.add_argument("--limb-sweep", type=int, default=12)
    su.add_argument("--weights", choices=("final", "best"), default="final",
                    help="which weights of each run folder: final.safetensors or best.safetensors")
    su.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", dest="overrides",
                    help="scenario override on top of every test scenario (repeatable), as limbs suite --set")
    args = parser.parse_args(argv)
    try:
        if args.command == "sweep":
            r = run_sweep(Sweep.load(args.sweep), args.out, args.address, args.limbs_bin)
            retried = {k: v for k, v in r.attempts.items() if v > 1}
            print(
                f"{len(r.written)} run folder(s) -> {args.out}/ in {r.wall_s:.0f} s"
                + (f"; {len(r.already_finished)} already finished" if r.already_finished else "")
                + (f"; retried: {retried}" if retried else "")
            )
        else:
            r = run_suite(args.models, args.out, args.address, args.episodes, args.steps, args.seed, args.sampled, args.limb_sweep, args.limbs_bin, args.weights,
                          args.overrides)
            print(f"{r.pairs} evaluations on Ray -> {args.out}/ in {r.wall_s:.0f} s")
            if r.skipped:
                for s in r.skipped:
                    print(f"skipped {s['model']}: {s['why']}", file=sys.stderr)
                return 1
    except (SweepError, FileNotFoundError, RuntimeError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
