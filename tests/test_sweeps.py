"""Sweeps end to end: one row per job with every launcher, failures isolated, collect, resume,
Ctrl-C, and tables from any mix of rows. Every sweep is tiny and runs into ``tmp_path``.

The jobs use a probe optimizer written as a user's plug-in (cross-entropy that can sleep, raise a
non-``ValueError``, and reports the threads its process got), passed with ``--config-dir``.
"""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from activeslam.experiments.collect import collect
from activeslam.experiments.markers import read_marker
from activeslam.experiments.registry import CONF_DIR
from activeslam.experiments.sweep import job_dir_name
from activeslam.reporting.results import make_row, write_table

REPO = Path(__file__).resolve().parents[1]

#: a tiny single_robot job (5 s in 20 steps, 2 segments) with a 2-iteration, 4-sample optimizer
TINY = [
    "scenario.dt=0.25",
    "scenario.duration_s=5",
    "scenario.segments=2",
    "evaluation.runs=2",
    "output.figures=false",
    "optimizer=probe",
]

PROBE = '''
import os
import time

from activeslam.optimizers.cem import CrossEntropy


class Probe(CrossEntropy):
    """Cross-entropy that can sleep first or raise, and reports its process's threads."""

    name = "probe"

    def __init__(self, sleep_s=0.0, explode=False, **kwargs):
        super().__init__(**kwargs)
        self.sleep_s, self.explode = float(sleep_s), explode

    def start(self, space, rng):
        if self.explode:
            raise RuntimeError("probe exploded on purpose")
        time.sleep(self.sleep_s)
        super().start(space, rng)

    def tell(self, z, costs):
        import numba
        return {**super().tell(z, costs), "omp_threads": os.environ.get("OMP_NUM_THREADS", "unset"),
                "numba_threads": numba.get_num_threads()}
'''


@pytest.fixture
def plugins(tmp_path):
    folder = tmp_path / "plugins"
    (folder / "optimizer").mkdir(parents=True)
    (folder / "probe.py").write_text(PROBE)
    (folder / "optimizer" / "probe.yaml").write_text(
        "_target_: probe.Probe\npopulation: 4\nmax_iterations: 2\nsleep_s: 0.0\nexplode: false\n"
    )
    return folder


def _env():
    env = dict(
        os.environ, PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])
    )
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        env.pop(var, None)  # the sweep itself must pin them
    env["NUMBA_NUM_THREADS"] = "2"
    return env


def sweep_cmd(plugins, sweep_dir, *args):
    return [
        sys.executable,
        "-m",
        "activeslam",
        "-m",
        "--config-dir",
        str(plugins),
        *TINY,
        *args,
        f"hydra.sweep.dir={sweep_dir}",
    ]


def sweep(plugins, sweep_dir, *args, timeout=240):
    return subprocess.run(
        sweep_cmd(plugins, sweep_dir, *args),
        cwd=sweep_dir.parent,
        env=_env(),
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
    )


def table(sweep_dir):
    return pd.read_parquet(sweep_dir / "results.parquet")


@pytest.mark.parametrize(
    "launcher",
    [
        ["hydra/launcher=parallel", "hydra.launcher.n_jobs=2"],
        ["hydra/launcher=submitit_local", "hydra.launcher.timeout_min=5"],
    ],
    ids=["joblib", "submitit_local"],
)
def test_parallel_launchers_give_one_row_per_job_with_pinned_threads(tmp_path, plugins, launcher):
    out = tmp_path / "sweep"
    proc = sweep(plugins, out, "seed=0,1,2,3", *launcher)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    rows = table(out)
    assert len(rows) == 4 and (rows["status"] == "ok").all()
    assert sorted(rows["seed"]) == [0, 1, 2, 3]
    assert rows["job"].is_unique and all("seed=" in job for job in rows["job"])
    for col in (
        "experiment",
        "job",
        "overrides",
        "run_dir",
        "started_at",
        "config_hash",
        "activeslam_version",
        "git_commit",
    ):
        assert col in rows.columns
    assert all(Path(d).is_dir() and Path(d).parent == out.resolve() for d in rows["run_dir"])
    assert (out / "results.csv").exists()
    # each job ran with one BLAS / numba thread, though the command's environment set none
    for run_dir in rows["run_dir"]:
        history = pd.read_parquet(Path(run_dir) / "history.parquet")
        assert (history["omp_threads"] == "1").all() and (history["numba_threads"] == 1).all()


def test_failures_are_rows_and_every_job_runs(tmp_path, plugins):
    out = tmp_path / "sweep"
    proc = sweep(plugins, out, "cost.w_trace=1,-1", "optimizer.explode=false,true")
    assert proc.returncode == 1, proc.stdout + proc.stderr
    rows = table(out)
    assert len(rows) == 4
    given = rows["overrides"].str.split()

    def pick(*items):
        return rows[given.apply(lambda o: all(i in o for i in items))]

    ok = pick("cost.w_trace=1", "optimizer.explode=False")
    assert ok["status"].tolist() == ["ok"]
    bad_value = pick("cost.w_trace=-1")
    assert (bad_value["status"] == "failed").all() and len(bad_value) == 2
    assert bad_value["error"].str.startswith("cost.w_trace:").all()
    assert (bad_value["error_type"] == "ParameterError").all()  # a ValueError naming the key
    boom = pick("cost.w_trace=1", "optimizer.explode=True")
    assert boom["status"].tolist() == ["failed"]
    assert boom["error_type"].tolist() == ["RuntimeError"]
    assert "probe exploded on purpose" in boom["error"].iloc[0]
    assert np.isnan(boom["cost_total"].iloc[0])
    assert "RuntimeError" in (Path(boom["run_dir"].iloc[0]) / "traceback.txt").read_text()
    # one line per failed job at the end, no traceback on the screen
    lines = [line for line in proc.stderr.splitlines() if line.startswith("error: job ")]
    assert len(lines) == 3, proc.stderr
    assert "Traceback" not in proc.stderr + proc.stdout

    # collect rebuilds the same table, twice; a job folder with no row is a missing row
    written = table(out)
    pd.testing.assert_frame_equal(collect(out), collect(out))
    pd.testing.assert_frame_equal(written, table(out))
    ghost = out / "ghost"
    (ghost / ".hydra").mkdir(parents=True)
    (ghost / ".hydra" / "overrides.yaml").write_text("- seed=7\n- optimizer=probe\n")
    again = subprocess.run(
        [sys.executable, "-m", "activeslam.collect", str(out)],
        env=_env(),
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert again.returncode == 0, again.stderr
    rows = table(out)
    assert len(rows) == 5 and rows["job"].is_unique
    missing = rows[rows["status"] == "missing"]
    assert missing["overrides"].tolist() == ["seed=7 optimizer=probe"]


def _ran_since(sweep_dir, t0_iso):
    return int((table(sweep_dir)["started_at"] > t0_iso).sum())


def _iso_now():
    from activeslam.experiments.markers import now_iso

    return now_iso()


def test_resume_runs_only_what_is_missing_and_never_overwrites(tmp_path, plugins):
    out = tmp_path / "sweep"
    assert sweep(plugins, out, "seed=0,1,2").returncode == 0
    before = table(out).set_index("job")
    lost = Path(before.index[before["seed"] == 1][0])
    (out / lost / "result.parquet").unlink()  # a job whose row got lost
    assert (collect(out)["status"] == "missing").sum() == 1

    t0 = _iso_now()
    proc = sweep(plugins, out, "seed=0,1,2,3", "resume=true")  # ... and a bigger sweep
    assert proc.returncode == 0, proc.stdout + proc.stderr
    rows = table(out)
    assert len(rows) == 4 and (rows["status"] == "ok").all() and rows["job"].is_unique
    assert _ran_since(out, t0) == 2  # seed 1 (missing) and seed 3 (new); 0 and 2 skipped
    assert proc.stdout.count("skipped: finished ok before") == 2

    # without resume, a finished job is not run again into its folder
    kept = pd.read_parquet(out / before.index[0] / "result.parquet")
    proc = sweep(plugins, out, "seed=0")
    assert proc.returncode == 1 and "resume" in proc.stderr
    pd.testing.assert_frame_equal(kept, pd.read_parquet(out / before.index[0] / "result.parquet"))
    # a different config under the same overrides (the plug-in's YAML changed) is refused
    yaml = plugins / "optimizer" / "probe.yaml"
    yaml.write_text(yaml.read_text().replace("population: 4", "population: 6"))
    proc = sweep(plugins, out, "seed=0", "resume=true")
    assert proc.returncode == 1 and "different config" in proc.stderr, proc.stderr
    pd.testing.assert_frame_equal(kept, pd.read_parquet(out / before.index[0] / "result.parquet"))


def _default_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def test_sigint_then_resume_gives_every_row_once(tmp_path, plugins):
    out = tmp_path / "sweep"
    args = ["optimizer.sleep_s=0,3", "seed=0"]
    proc = subprocess.Popen(
        sweep_cmd(plugins, out, *args),
        cwd=tmp_path,
        env=_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        # Ctrl-C as a terminal delivers it, also when this suite runs in the background (where
        # the shell hands its children SIGINT ignored)
        preexec_fn=_default_sigint,
    )
    deadline = time.time() + 120
    running = None
    while time.time() < deadline and running is None:
        time.sleep(0.1)
        for marker in out.glob("*/job.json"):
            state = read_marker(marker.parent)
            if state and state["status"] == "running" and "sleep_s=3" in marker.parent.name:
                running = marker.parent
    assert running is not None, "the second job never started"
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    rows = collect(out)
    assert sorted(rows["status"]) == ["interrupted", "ok"]
    assert "Ctrl-C" in rows.loc[rows["status"] == "interrupted", "error"].iloc[0]
    assert read_marker(running)["status"] == "interrupted"

    done = sweep(plugins, out, *args, "resume=true")
    assert done.returncode == 0, done.stdout + done.stderr
    rows = table(out)
    assert len(rows) == 2 and (rows["status"] == "ok").all() and rows["job"].is_unique


def test_job_folder_names_are_readable_safe_and_distinct():
    assert job_dir_name("optimizer=cem,seed=3") == "optimizer=cem,seed=3"
    assert job_dir_name("") == "default"
    a, b = job_dir_name("x=[1,2]"), job_dir_name("x=_1,2_")
    assert a != b and "/" not in job_dir_name("+study/reduced=a") and a.startswith("x=_1,2_")
    long = job_dir_name("k=" + "v" * 400)
    assert len(long) < 255 and long != job_dir_name("k=" + "v" * 399)


def _options(group):
    return sorted(p.stem for p in (CONF_DIR / group).glob("*.yaml"))


def test_rows_of_every_option_save_together(tmp_path):
    """Rows from every optimizer, estimator, cost and scenario YAML, a sharpness list, a huge
    integer and a failed row all go into one table, and read back the same values.
    """
    rows = []
    combos = (
        [("optimizer", o) for o in _options("optimizer")]
        + [("estimator", e) for e in _options("estimator")]
        + [("cost", c) for c in _options("cost")]
        + [("scenario", s) for s in _options("scenario")]
    )
    extra = [
        ["optimizer=casadi", "optimizer.sharpness=[5.0,20.0]"],
        ["optimizer=scp", "++optimizer.flag=true"],
        ["optimizer=cem", "++optimizer.flag=3", "++optimizer.big=99999999999999999999999"],
    ]
    for overrides in [[f"{g}={o}"] for g, o in combos] + extra:
        with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
            cfg = compose("config", overrides=overrides)
        plain = OmegaConf.to_container(cfg, resolve=True)
        choices = {
            g: str(OmegaConf.select(cfg, f"{g}._target_"))
            for g in ("estimator", "cost", "optimizer")
        }
        choices["scenario"] = cfg.scenario.name
        rows.append(make_row(plain, choices, {"cost_total": 1.0, "optimizer_status": "ok"}))
    rows.append(make_row({"seed": 10**30}, {}, error="seed: bad", error_type="ValueError"))
    path = write_table(rows, tmp_path / "results.parquet")
    back = pd.read_parquet(path)
    assert len(back) == len(rows) and back["status"].tolist()[-1] == "failed"
    assert pd.isna(back["seed"].iloc[-1]) and back["seed"].iloc[0] == 0
    sharp = back["cfg.optimizer.sharpness"]
    assert "[5.0, 20.0]" in sharp.tolist() and "100.0" in sharp.tolist()  # one text form
    assert set(back["cfg.optimizer.flag"].dropna()) == {"true", "3"}
    assert back["cfg.optimizer.big"].dropna().tolist() == ["99999999999999999999999"]
    assert pd.read_csv(tmp_path / "results.csv").shape[0] == len(rows)


def test_pin_threads_caps_the_loaded_libraries(monkeypatch):
    """``threads`` reaches numba and torch when they are already loaded (a job's process)."""
    torch = pytest.importorskip("torch")
    import numba

    from activeslam.experiments import sweep

    for var in sweep.THREAD_ENV:  # restored after the test
        monkeypatch.setenv(var, os.environ.get(var, ""))
    before = torch.get_num_threads(), numba.get_num_threads()
    try:
        sweep.pin_threads(1)
        assert torch.get_num_threads() == 1 and numba.get_num_threads() == 1
        assert all(os.environ[var] == "1" for var in sweep.THREAD_ENV)
    finally:
        torch.set_num_threads(before[0])
        numba.set_num_threads(before[1])
