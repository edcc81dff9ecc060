"""Tuning: a two-process SQLite study, a two-worker PostgreSQL study that survives a killed
worker, and the best trial's config rerun from the CLI bit for bit."""

from __future__ import annotations

import json
import os
import pwd
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from glob import glob
from pathlib import Path

import pytest

optuna = pytest.importorskip("optuna")
from optuna.trial import TrialState  # noqa: E402

import purkinje  # noqa: E402
from purkinje import tune  # noqa: E402

from conftest import small_config  # noqa: E402

SPACE = """
[study]
name = "{name}"
base = "base.toml"
condition = "recommended"
objective = "best_mse"
trials = {trials}
seed = 5
pruner = "median"
n_startup_trials = 2
n_warmup_steps = 0

[fixed]
"condition.loop.max_steps" = {steps}

[space]
"condition.loop.kappa" = {{ float = [0.2, 1.0] }}
"condition.loop.learner.adam.learning_rate" = {{ float = [1e-3, 3e-1], log = true }}
"condition.loop.learner.epochs" = {{ int = [5, 60] }}
"""


def write_space(dir: Path, name: str, trials: int, steps: int = 3) -> Path:
    (dir / "base.toml").write_text(purkinje.config_toml(small_config()))
    path = dir / "space.toml"
    path.write_text(SPACE.format(name=name, trials=trials, steps=steps))
    return path


def worker(space: Path, storage: str, out: Path, cache: Path, *extra: str) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "purkinje.tune", "run", str(space), "--storage", storage,
           "--out", str(out), "--cache", str(cache), "--threads", "1", *extra]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def check_study(study, trials: int, workers: int) -> None:
    finished = study.get_trials(states=(TrialState.COMPLETE, TrialState.PRUNED))
    numbers = [t.number for t in study.trials]
    assert len(numbers) == len(set(numbers))
    # concurrent starts may add at most one trial per other worker
    assert trials <= len(finished) <= trials + workers - 1
    assert not study.get_trials(states=(TrialState.RUNNING, TrialState.WAITING))
    complete = study.get_trials(states=(TrialState.COMPLETE,))
    assert complete and all("config_toml" in t.user_attrs for t in complete)
    # every trial's parameters were drawn once: no two finished trials share them
    params = [tuple(sorted(t.params.items())) for t in finished]
    assert len(params) == len(set(params))


def rerun_best(cli: Path, study_name: str, storage: str, tmp: Path, cache: Path, value: float):
    best = subprocess.run(
        [sys.executable, "-m", "purkinje.tune", "best", study_name, "--storage", storage],
        check=True, capture_output=True, text=True,
    ).stdout
    entry = shutil.which("purkinje-tune", path=str(Path(sys.executable).parent))
    if entry:
        again = subprocess.run([entry, "best", study_name, "--storage", storage],
                               check=True, capture_output=True, text=True).stdout
        assert again == best
    path = tmp / "best.toml"
    path.write_text(best)
    subprocess.run([str(cli), "run", "--config", str(path), "--out", str(tmp / "rerun"),
                    "--cache", str(cache), "--quiet", "--no-report"],
                   check=True, capture_output=True)
    summary = json.loads((tmp / "rerun" / "summary.json").read_text())
    assert summary["conditions"][0]["best_mse_px2"] == value  # bit for bit


def test_space_errors(tmp_path):
    with pytest.raises(ValueError, match="objective"):
        tune.Space({"study": {"objective": "fastest"}})
    with pytest.raises(ValueError, match="unknown"):
        tune.Space({"study": {"trails": 3}})
    space = tune.Space({"study": {"condition": "recommended"},
                        "space": {"condition.loop.nope": {"float": [0, 1]}}})
    with pytest.raises(ValueError, match="nope"):
        space.config_for({"condition.loop.nope": 0.5})
    with pytest.raises(ValueError, match="condition"):
        tune.Space({"study": {"condition": "missing"}}).base_config()


def test_two_process_sqlite_study_and_best_rerun(tmp_path, cache_dir, cli):
    space = write_space(tmp_path, "sq", trials=5)
    storage = f"sqlite:///{tmp_path / 'sq.db'}"
    # one process spawning two worker processes on the one SQLite file
    p = subprocess.run(
        [sys.executable, "-m", "purkinje.tune", "run", str(space), "--storage", storage,
         "--workers", "2", "--out", str(tmp_path / "out"), "--cache", str(cache_dir),
         "--threads", "1"],
        capture_output=True, text=True, timeout=600,
    )
    assert p.returncode == 0, p.stdout + p.stderr
    study = optuna.load_study(study_name="sq", storage=storage)
    check_study(study, 5, 2)
    pids = {t.user_attrs["pid"] for t in study.trials}
    assert len(pids) == 2, "both workers ran trials"
    rerun_best(cli, "sq", storage, tmp_path, cache_dir, study.best_value)


def test_pruning_reports_every_step(tmp_path, cache_dir):
    space = tune.load_space(write_space(tmp_path, "prune", trials=4, steps=4))
    storage = f"sqlite:///{tmp_path / 'p.db'}"
    study = tune.optimize(space, storage, tmp_path / "out", worker_id=0, cache=cache_dir,
                          threads=1)
    for t in study.get_trials(states=(TrialState.COMPLETE,)):
        # best-so-far after every step, steps 0..: non-increasing
        values = [t.intermediate_values[k] for k in sorted(t.intermediate_values)]
        assert len(values) >= 2 and values == sorted(values, reverse=True)
        assert values[-1] == t.value
    for t in study.get_trials(states=(TrialState.PRUNED,)):
        assert t.intermediate_values


# --- PostgreSQL ---------------------------------------------------------------------------


def _pg_bin(name: str) -> str | None:
    found = sorted(glob(f"/usr/lib/postgresql/*/bin/{name}"))
    return found[-1] if found else shutil.which(name)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def postgres():
    """A throw-away PostgreSQL cluster on a local port (Debian's `postgresql` package)."""
    initdb, pg_ctl = _pg_bin("initdb"), _pg_bin("pg_ctl")
    if not (initdb and pg_ctl):
        pytest.skip("PostgreSQL is not installed (apt-get install postgresql): skipped")
    pytest.importorskip("psycopg2", reason="psycopg2 is not installed: PostgreSQL test skipped")
    root = Path(tempfile.mkdtemp(prefix="purkinje-pg-", dir="/tmp"))
    os.chmod(root, 0o755)
    prefix: list[str] = []
    if os.geteuid() == 0:  # PostgreSQL refuses to run as root
        try:
            user = pwd.getpwnam("postgres")
        except KeyError:
            pytest.skip("running as root without a `postgres` user: PostgreSQL test skipped")
        os.chown(root, user.pw_uid, user.pw_gid)
        prefix = ["runuser", "-u", "postgres", "--"]
    data, port = root / "data", _free_port()
    subprocess.run([*prefix, initdb, "-D", str(data), "-A", "trust", "-U", "tune", "-N"],
                   check=True, capture_output=True)
    opts = f"-p {port} -k {root} -c listen_addresses=127.0.0.1 -c fsync=off"
    subprocess.run([*prefix, pg_ctl, "-D", str(data), "-o", opts, "-l", str(root / "log"),
                    "-w", "start"], check=True, capture_output=True)
    try:
        import psycopg2

        conn = psycopg2.connect(host="127.0.0.1", port=port, user="tune", dbname="postgres")
        conn.autocommit = True
        conn.cursor().execute("CREATE DATABASE tune")
        conn.close()
        yield tune.storage_url(f"postgresql://tune@127.0.0.1:{port}/tune")
    finally:
        subprocess.run([*prefix, pg_ctl, "-D", str(data), "-m", "immediate", "stop"],
                       capture_output=True)
        shutil.rmtree(root, ignore_errors=True)


def test_postgres_two_workers_survive_a_killed_worker(postgres, tmp_path, cache_dir, cli):
    trials = 6
    space = write_space(tmp_path, "pg", trials=trials, steps=4)
    a = worker(space, postgres, tmp_path / "out", cache_dir, "--worker-id", "0")
    # the first worker creates the study; the second joins it by name
    deadline = time.time() + 120
    while time.time() < deadline:
        try:
            optuna.load_study(study_name="pg", storage=postgres)
            break
        except KeyError:
            time.sleep(0.2)
    b = worker(space, postgres, tmp_path / "out", cache_dir, "--worker-id", "1")
    killed = None
    deadline = time.time() + 300
    while killed is None and time.time() < deadline:
        study = optuna.load_study(study_name="pg", storage=postgres)
        running = [t for t in study.get_trials(states=(TrialState.RUNNING,))
                   if t.user_attrs.get("pid") == a.pid]
        if running:  # mid-trial: a trial's shared stages alone take a second or more
            a.send_signal(signal.SIGKILL)
            a.wait()
            killed = running[0].number
        time.sleep(0.1)
    assert killed is not None, "worker A never ran a trial"
    out, _ = b.communicate(timeout=600)
    assert b.returncode == 0, out
    study = optuna.load_study(study_name="pg", storage=postgres)
    by_number = {t.number: t for t in study.trials}
    assert by_number[killed].state == TrialState.FAIL
    retried = [t for t in study.trials
               if optuna.storages.RetryHeartbeatStaleTrialCallback.retried_trial_number(t)
               == killed]
    assert len(retried) == 1 and retried[0].state in (TrialState.COMPLETE, TrialState.PRUNED)
    assert retried[0].params == by_number[killed].params
    check_study(study, trials, 2)
    rerun_best(cli, "pg", postgres, tmp_path, cache_dir, study.best_value)


def test_mse_at_step_objective(tmp_path, cache_dir):
    path = write_space(tmp_path, "at", trials=2, steps=3)
    text = path.read_text().replace('objective = "best_mse"', 'objective = "mse_at_step"\nstep = 1')
    path.write_text(text.replace('pruner = "median"', 'pruner = "none"'))
    space = tune.load_space(path)
    study = tune.optimize(space, f"sqlite:///{tmp_path / 'at.db'}", tmp_path / "out",
                          cache=cache_dir, threads=1)
    for t in study.get_trials(states=(TrialState.COMPLETE,)):
        result = tmp_path / "out" / "at" / f"trial-{t.number}" / "runs" / "recommended" / "run-0"
        mse = json.loads((result / "result.json").read_text())["mse_px2"]
        assert t.value == mse[1]
        assert t.intermediate_values[1] == mse[1]
