"""Tuning an experiment condition's settings with Optuna: ``purkinje-tune`` / ``python -m
purkinje.tune``.

A search space (TOML) names a base config (a preset or a TOML file), the condition to tune,
fixed overrides, the keys to search and the objective::

    [study]
    name = "recommended"        # the study's name in the storage (workers join it by name)
    base = "run"                # a preset (`purkinje config --default`) or a config TOML
    condition = "recommended"   # the condition tuned (the others are dropped)
    objective = "best_mse"      # its best MSE (mean over runs), or "mse_at_step" with `step`
    trials = 12                 # trials finished (complete or pruned) before workers stop
    seed = 0                    # the sampler's seed (worker i uses seed + i)
    pruner = "median"           # or "none"; median: n_startup_trials, n_warmup_steps

    [fixed]                     # dotted keys set in every trial (here: smaller sizes)
    "babble.points" = 300
    "condition.loop.max_steps" = 8

    [space]                     # dotted keys: `condition.` = the tuned condition, else the config
    "condition.loop.kappa" = { float = [0.2, 1.0] }
    "condition.loop.learner.adam.learning_rate" = { float = [1e-4, 1e-1], log = true }
    "condition.loop.learner.epochs" = { int = [5, 60] }
    "reservoirs.rebasics.spectral_radius" = { float = [0.9, 1.5] }

A `choices` list may hold tables, and the key is then set to the chosen table whole — the
learner with its own settings, say ``"condition.loop.learner" = { choices = [{ kind = "adam"
}, { kind = "ridge" }] }`` (then without keys below it: the space has no conditional keys).
Every training step's MSE (the best so far for ``best_mse``) is reported to Optuna as an
intermediate value, so the pruner stops hopeless trials after the step in progress. Storage:
an SQLite file (default ``sqlite:///<name>.db``; several worker processes on one machine) or
any Optuna RDB URL (``postgresql://user:pass@host/db`` for several machines). Workers started
anywhere with the same space and storage join the study; a worker killed mid-trial leaves a
trial that the others mark failed (heartbeat) and run again.

``purkinje-tune best STUDY --storage URL`` prints the best trial's config as TOML, which
``purkinje run --config FILE`` runs unchanged and reproduces bit for bit.
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import os
import socket
import subprocess
import sys
import threading
import time
import tomllib
import zlib
from pathlib import Path
from typing import Any

import purkinje

__all__ = ["Space", "load_space", "objective_for", "optimize", "best_config", "main"]

HEARTBEAT_S = 2
GRACE_S = 6


class Space:
    """A parsed search-space file."""

    def __init__(self, data: dict[str, Any], origin: str = "<space>") -> None:
        study = data.get("study", {})
        unknown = set(data) - {"study", "fixed", "space"}
        if unknown:
            raise ValueError(f"{origin}: unknown tables {sorted(unknown)} (study, fixed, space)")
        known = {
            "name", "base", "condition", "objective", "step", "trials", "seed", "runs",
            "pruner", "n_startup_trials", "n_warmup_steps",
        }
        bad = set(study) - known
        if bad:
            raise ValueError(f"{origin}: unknown [study] keys {sorted(bad)}")
        self.origin = origin
        self.name: str = study.get("name", Path(origin).stem)
        self.base: str | dict = study.get("base", "run")
        if isinstance(self.base, str) and self.base not in purkinje.presets():
            base = Path(self.base)
            if not base.is_absolute():
                base = Path(origin).parent / base
            self.base = str(base)
        self.condition: str | None = study.get("condition")
        self.objective: str = study.get("objective", "best_mse")
        if self.objective not in ("best_mse", "mse_at_step"):
            raise ValueError(f"{origin}: objective must be best_mse or mse_at_step")
        self.step: int | None = study.get("step")
        if self.objective == "mse_at_step" and self.step is None:
            raise ValueError(f"{origin}: objective mse_at_step needs [study] step")
        self.trials: int = int(study.get("trials", 20))
        self.seed: int = int(study.get("seed", 0))
        self.runs: int | None = study.get("runs")
        self.pruner: str = study.get("pruner", "median")
        if self.pruner not in ("median", "none"):
            raise ValueError(f"{origin}: pruner must be median or none")
        self.n_startup_trials: int = int(study.get("n_startup_trials", 3))
        self.n_warmup_steps: int = int(study.get("n_warmup_steps", 1))
        self.fixed: dict[str, Any] = dict(data.get("fixed", {}))
        self.space: dict[str, dict[str, Any]] = dict(data.get("space", {}))
        for key, spec in self.space.items():
            kinds = {"float", "int", "choices"} & set(spec)
            if len(kinds) != 1 or set(spec) - {"float", "int", "choices", "log", "step"}:
                raise ValueError(
                    f"{origin}: space key {key!r}: expected one of float = [lo, hi], "
                    "int = [lo, hi] (optional log, step) or choices = [...]"
                )

    def base_config(self) -> dict[str, Any]:
        """The base config with only the tuned condition and the fixed keys applied."""
        cfg = purkinje.config(self.base, runs=self.runs)
        names = [c["name"] for c in cfg["conditions"]]
        name = self.condition or names[0]
        if name not in names:
            raise ValueError(f"{self.origin}: condition {name!r} is not in the base ({names})")
        cfg["conditions"] = [c for c in cfg["conditions"] if c["name"] == name]
        cfg.pop("compare_to", None)
        cfg["name"] = f"tune-{self.name}"
        for key, value in self.fixed.items():
            set_key(cfg, key, value)
        return cfg

    def suggest(self, trial: Any) -> dict[str, Any]:
        """The trial's values for every key of the space."""
        out = {}
        for key, spec in self.space.items():
            if "float" in spec:
                lo, hi = spec["float"]
                out[key] = trial.suggest_float(
                    key, float(lo), float(hi), log=bool(spec.get("log", False)),
                    step=spec.get("step"),
                )
            elif "int" in spec:
                lo, hi = spec["int"]
                out[key] = trial.suggest_int(
                    key, int(lo), int(hi), log=bool(spec.get("log", False)),
                    step=int(spec.get("step", 1)),
                )
            else:
                choices = list(spec["choices"])
                if any(isinstance(c, (dict, list)) for c in choices):
                    # tables (e.g. a learner with its settings): chosen by their JSON text
                    labels = [json.dumps(c, sort_keys=True) for c in choices]
                    out[key] = json.loads(trial.suggest_categorical(key, labels))
                else:
                    out[key] = trial.suggest_categorical(key, choices)
        return out

    def config_for(self, values: dict[str, Any]) -> dict[str, Any]:
        """The base config with `values` set (validated by purkinje: errors name the key)."""
        cfg = copy.deepcopy(self.base_config())
        for key, value in values.items():
            set_key(cfg, key, value)
        return purkinje.config(cfg)


def load_space(path: str | Path) -> Space:
    """Reads a search-space TOML file."""
    with open(path, "rb") as f:
        return Space(tomllib.load(f), str(path))


def set_key(cfg: dict[str, Any], key: str, value: Any) -> None:
    """Sets a dotted key: ``condition.X`` in the (only) condition, anything else in the config."""
    parts = key.split(".")
    if parts[0] == "condition":
        if len(cfg.get("conditions", [])) != 1:
            raise ValueError(f"{key}: `condition.` keys need exactly one condition")
        node: Any = cfg["conditions"][0]
        parts = parts[1:]
    else:
        node = cfg
    for i, p in enumerate(parts[:-1]):
        if not isinstance(node, dict) or p not in node or not isinstance(node[p], dict):
            raise ValueError(f"{key}: no table {'.'.join(parts[: i + 1])!r} in the config")
        node = node[p]
    if not isinstance(node, dict) or parts[-1] not in node:
        raise ValueError(f"{key}: no key {parts[-1]!r} there (see `purkinje config --default`)")
    node[parts[-1]] = value


def objective_value(space: Space, summary: dict[str, Any], out: Path) -> float:
    """The trial's value from its summary (best_mse) or its runs' results (mse_at_step)."""
    cond = summary["conditions"][0]
    if space.objective == "best_mse":
        return float(cond["best_mse_px2"])
    values = []
    for run_dir in sorted((out / "runs" / cond["name"]).glob("run-*")):
        mse = json.loads((run_dir / "result.json").read_text())["mse_px2"]
        values.append(mse[min(int(space.step or 0), len(mse) - 1)])
    return float(sum(values) / len(values))


def objective_for(space: Space, out_root: Path, cache: Any = True, threads: int | None = None):
    """An Optuna objective running one experiment per trial into ``out_root/trial-N``."""
    import optuna

    def objective(trial: "optuna.Trial") -> float:
        values = space.suggest(trial)
        cfg = space.config_for(values)
        trial.set_user_attr("config_toml", purkinje.config_toml(cfg))
        trial.set_user_attr("host", socket.gethostname())
        trial.set_user_attr("pid", os.getpid())
        out = out_root / f"trial-{trial.number}"
        runs = int(cfg["runs"])
        by_step: dict[int, list[float]] = {}
        reported: set[int] = set()
        lock = threading.Lock()
        pruned = {"step": None}

        def on_step(ev: dict[str, Any]) -> bool:
            v = ev["best_mse_px2"] if space.objective == "best_mse" else ev["mse_px2"]
            with lock:
                step = int(ev["step"])
                by_step.setdefault(step, []).append(float(v))
                if len(by_step[step]) < runs or step in reported:
                    return pruned["step"] is not None
                reported.add(step)
                trial.report(sum(by_step[step]) / runs, step)
                if trial.should_prune():
                    pruned["step"] = step
                return pruned["step"] is not None

        try:
            summary = purkinje.experiment(
                cfg, out=out, force=True, report=False, cache=cache, threads=threads,
                on_step=on_step,
            )
        except purkinje.Interrupted:
            if pruned["step"] is not None:
                raise optuna.TrialPruned(f"pruned at step {pruned['step']}") from None
            raise
        value = objective_value(space, summary, out)
        if not math.isfinite(value):
            raise ValueError(f"objective is {value}")
        return value

    return objective


def default_storage(space: Space) -> str:
    return f"sqlite:///{space.name}.db"


def _quiet_experimental() -> None:
    import warnings

    import optuna

    # heartbeats and the retry of stale trials are marked experimental in Optuna
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)


def storage_url(url: str) -> str:
    """`postgresql://` through psycopg2 when psycopg (3, SQLAlchemy 2.1's default) is missing."""
    import importlib.util

    if url.startswith("postgresql://") and importlib.util.find_spec("psycopg") is None:
        if importlib.util.find_spec("psycopg2") is not None:
            return "postgresql+psycopg2://" + url[len("postgresql://"):]
    return url


def make_storage(url: str):
    """An RDB storage with heartbeats (stale trials of killed workers are failed and retried)."""
    import optuna

    _quiet_experimental()
    url = storage_url(url)

    kwargs: dict[str, Any] = {}
    if url.startswith("sqlite"):
        kwargs["engine_kwargs"] = {"connect_args": {"timeout": 120}}
    retry = getattr(optuna.storages, "RetryHeartbeatStaleTrialCallback", None)
    if retry is not None:
        kwargs["heartbeat_stale_trial_callback"] = retry(max_retry=3)
    else:  # Optuna < 4.9
        kwargs["failed_trial_callback"] = optuna.storages.RetryFailedTrialCallback(max_retry=3)
    return optuna.storages.RDBStorage(
        url, heartbeat_interval=HEARTBEAT_S, grace_period=GRACE_S, **kwargs
    )


def open_study(space: Space, storage: str, worker_id: int | None):
    import optuna

    if worker_id is None:
        seed = zlib.crc32(f"{socket.gethostname()}-{os.getpid()}".encode()) + space.seed
    else:
        seed = space.seed + worker_id
    pruner = (
        optuna.pruners.MedianPruner(
            n_startup_trials=space.n_startup_trials, n_warmup_steps=space.n_warmup_steps
        )
        if space.pruner == "median"
        else optuna.pruners.NopPruner()
    )
    return optuna.create_study(
        study_name=space.name,
        storage=make_storage(storage),
        load_if_exists=True,
        direction="minimize",
        sampler=optuna.samplers.TPESampler(seed=seed, n_startup_trials=space.n_startup_trials),
        pruner=pruner,
    )


def _counts(study) -> tuple[int, int]:
    """(trials finished, running or waiting), after failing (and re-queueing) stale ones."""
    import optuna
    from optuna.trial import TrialState

    optuna.storages.fail_stale_trials(study)
    done = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE, TrialState.PRUNED))
    busy = study.get_trials(deepcopy=False, states=(TrialState.RUNNING, TrialState.WAITING))
    return len(done), len(busy)


def optimize(
    space: Space,
    storage: str | None = None,
    out: str | Path = "tune",
    worker_id: int | None = 0,
    cache: Any = True,
    threads: int | None = None,
):
    """One worker: runs trials until the study has ``space.trials`` finished or running
    (a concurrent start may add one more per other worker). Returns the study."""
    study = open_study(space, storage or default_storage(space), worker_id)
    study.set_user_attr("objective", space.objective)
    objective = objective_for(space, Path(out) / space.name, cache=cache, threads=threads)
    while True:
        done, busy = _counts(study)
        if done + busy < space.trials or (busy and _waiting(study)):
            study.optimize(objective, n_trials=1, catch=(purkinje.PurkinjeError,))
        elif busy:
            # other workers' trials are running: wait for them to finish, or to go stale
            # (a killed worker) and be re-queued here
            time.sleep(HEARTBEAT_S)
        else:
            return study


def _waiting(study) -> bool:
    from optuna.trial import TrialState

    return bool(study.get_trials(deepcopy=False, states=(TrialState.WAITING,)))


def best_config(study_name: str, storage: str) -> str:
    """The best trial's config TOML (what `purkinje run --config` runs unchanged)."""
    import optuna

    study = optuna.load_study(study_name=study_name, storage=storage_url(storage))
    return study.best_trial.user_attrs["config_toml"]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="purkinje-tune", description="Tune an experiment condition with Optuna."
    )
    sub = parser.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="run tuning workers on a search space")
    r.add_argument("space", help="search-space TOML file")
    r.add_argument("--storage", help="Optuna RDB URL (default sqlite:///<study>.db)")
    r.add_argument("--study", help="study name (default: [study] name)")
    r.add_argument("--trials", type=int, help="trials in the study (default: [study] trials)")
    r.add_argument("--seed", type=int, help="sampler seed (default: [study] seed)")
    r.add_argument("--workers", type=int, default=1, help="worker processes on this machine")
    r.add_argument(
        "--worker-id", type=int,
        help="this worker's index (sampler seed + index; e.g. $SLURM_ARRAY_TASK_ID); "
        "default: 0 with --workers 1, else per process",
    )
    r.add_argument("--out", default="tune", help="results folder (trial-N below OUT/STUDY)")
    r.add_argument("--cache", help="reservoir cache folder (default: the CLI's)")
    r.add_argument("--no-cache", action="store_true", help="no reservoir cache")
    r.add_argument("--threads", type=int, help="threads per worker")
    b = sub.add_parser("best", help="print the best trial's config TOML")
    b.add_argument("study")
    b.add_argument("--storage", help="Optuna RDB URL (default sqlite:///<study>.db)")
    args = parser.parse_args(argv)
    if args.command == "best":
        print(best_config(args.study, args.storage or f"sqlite:///{args.study}.db"), end="")
        return 0
    space = load_space(args.space)
    if args.study:
        space.name = args.study
    if args.trials is not None:
        space.trials = args.trials
    if args.seed is not None:
        space.seed = args.seed
    storage = args.storage or default_storage(space)
    cache: Any = False if args.no_cache else (args.cache or True)
    if args.workers > 1:
        open_study(space, storage, 0)  # create it once, before the workers race to
        base = args.worker_id or 0
        procs = []
        for i in range(args.workers):
            cmd = [
                sys.executable, "-m", "purkinje.tune", "run", args.space, "--storage", storage,
                "--study", space.name, "--trials", str(space.trials), "--seed", str(space.seed),
                "--worker-id", str(base + i), "--out", args.out,
            ]
            if args.no_cache:
                cmd.append("--no-cache")
            elif args.cache:
                cmd += ["--cache", args.cache]
            if args.threads:
                cmd += ["--threads", str(args.threads)]
            procs.append(subprocess.Popen(cmd))
        codes = [p.wait() for p in procs]
        return max(codes)
    worker_id = args.worker_id if args.worker_id is not None else 0
    study = optimize(space, storage, args.out, worker_id, cache, args.threads)
    try:
        best = study.best_trial
        print(f"best trial {best.number}: {best.value!r} px² {best.params}")
    except ValueError:
        print("no trial completed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
