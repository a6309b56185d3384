"""The paper study: one command per experiment, one for all; a claims report over the seeds.

    python studies/paper/run.py fig1                       # Fig. 1, paper scale, 10 seeds
    python studies/paper/run.py fig1 --profile reduced     # quick check (dt = 0.25)
    python studies/paper/run.py all --jobs 2               # every experiment, joblib, 2 jobs
    python studies/paper/run.py report --out DIR           # rebuild REPORT.md and the figures
    python studies/paper/run.py controls --profile reduced --out DIR --main M1,M2
                                                           # the negative controls (issue 21)

Experiments: fig1, fig1_left, fig2_3, fig4_7, fig8_10, fig11, costs, optimizers (see
``studies/paper/experiments.py``). Each is a set of Hydra multirun sweeps over the seeds
(``python -m activeslam -m experiment=<preset> ... seed=0,1,...``) into
``OUT/<experiment>/<preset>[/<variant>]/``; the weights come from the presets in
``conf/experiment/``. Then ``OUT/REPORT.md`` (one row per claim: mean, 95% interval over seeds,
whether it holds), ``OUT/claims.csv``, ``OUT/results.csv`` and ``OUT/figures/`` are rebuilt from
every sweep in ``OUT``.

A sweep folder whose jobs all finished with the same spec on the same commit (clean checkout) is
reused (so ``all`` after ``fig1`` does not redo Fig. 1); one from other code is refused unless
``--force``; an unfinished one is resumed with the app's ``resume=true`` where the app
has it (only the missing and failed jobs run); a different one, or an unfinished one without
``resume``, is an error unless ``--force`` (which deletes and reruns it). Exit status 1 when any
job failed or is missing.

``controls`` runs each negative control of ``experiments.CONTROLS`` (``--controls`` picks some):
its experiments under its condition into ``OUT/<control>/`` (each a study folder with its own
``REPORT.md``), then ``OUT/REPORT.md`` and ``OUT/controls.csv`` set every claim of the main study
folders ``--main`` against its verdict under the controls that target it.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

# ruff: noqa: E402 -- run as a script: the repository goes on sys.path before ``studies`` is imported
from studies.paper import experiments as E
from studies.paper.report import load_results, write_controls_report, write_report

THREAD_ENV = {k: "1" for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}


def _parse_set(items) -> dict:
    out = {}
    for item in items or ():
        for tok in item.split():
            if tok.startswith("~"):
                out[tok] = None
                continue
            key, sep, value = tok.partition("=")
            if not sep or not key:
                raise ValueError(f"--set: expected KEY=VALUE, got {tok!r}")
            out[key] = value
    return out


def sweep_command(sweep: E.Sweep, folder: Path, jobs: int) -> list[str]:
    cmd = [
        sys.executable,
        "-m",
        "activeslam",
        "-m",
        *sweep.override_list(),
        f"seed={','.join(str(s) for s in sweep.seeds)}",
        f"hydra.sweep.dir={folder}",
    ]
    if jobs > 1:
        if importlib.util.find_spec("hydra_plugins.hydra_joblib_launcher") is None:
            raise ValueError(
                "--jobs: > 1 needs hydra-joblib-launcher (pip install hydra-joblib-launcher)"
            )
        cmd += ["hydra/launcher=joblib", f"hydra.launcher.n_jobs={jobs}"]
    return cmd


def _complete(folder: Path, spec: dict) -> str:
    """The state of a study folder: complete, different, stale, incomplete, absent or foreign."""
    path = folder / "sweep.json"
    if not folder.exists():
        return "absent"
    if not path.exists():
        return "foreign"
    recorded = json.loads(path.read_text())
    code = recorded.pop("code", None)
    if recorded != spec:
        return "different"
    # the presets' YAMLs and the code are not in the overrides: a sweep from another commit (or
    # from uncommitted edits) may hold other results under the same spec, so it is not reused
    current = code_version()
    if code != current or current.endswith("+dirty") or current == "unknown":
        return "stale"
    df = load_results(folder)
    ok = set(df[df["status"] == "ok"]["seed"].astype(int)) if not df.empty else set()
    return "complete" if set(spec["seeds"]) <= ok else "incomplete"


def code_version() -> str:
    """``git describe``-style commit of the code a sweep runs (``+dirty``: uncommitted edits)."""
    try:
        rev = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            cwd=REPO,
            timeout=10,
            check=False,
        )
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            cwd=REPO,
            timeout=10,
            check=False,
        )
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    if rev.returncode:
        return "unknown"
    return rev.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")


def run_sweep(sweep: E.Sweep, out: Path, jobs: int, force: bool) -> int:
    folder = (out / sweep.experiment / sweep.folder).resolve()
    spec = sweep.spec()
    state = _complete(folder, spec)
    if state == "complete" and not force:
        print(f"[{sweep.experiment}] {sweep.folder}: complete, reused", flush=True)
        return 0
    if state == "foreign":
        raise ValueError(
            f"--out: {folder} exists and is not a study sweep (no sweep.json); choose another --out"
        )
    if state == "stale" and not force:
        raise ValueError(
            f"--out: {folder} holds a sweep of this spec run on other code (its "
            f"sweep.json 'code' vs {code_version()}); pass --force to delete and "
            "rerun it, or choose another --out"
        )
    resume = state == "incomplete" and not force and E.supports_resume()
    if resume:
        print(f"[{sweep.experiment}] {sweep.folder}: incomplete, resumed (resume=true)", flush=True)
    elif state in ("different", "incomplete", "complete", "stale"):
        if not force:
            raise ValueError(
                f"--out: {folder} holds an {state} sweep "
                f"{'of another spec' if state == 'different' else ''}; pass "
                "--force to delete and rerun it, or choose another --out"
            )
        shutil.rmtree(folder)
    E.write_spec(sweep, folder, code=code_version())
    cmd = sweep_command(sweep, folder, jobs) + (["resume=true"] if resume else [])
    t0 = time.perf_counter()
    env = {**os.environ, **THREAD_ENV}
    with open(folder / "sweep.log", "a" if resume else "w") as log:
        log.write(" ".join(cmd) + "\n")
        log.flush()
        rc = subprocess.call(cmd, cwd=REPO, stdout=log, stderr=subprocess.STDOUT, env=env)
    if importlib.util.find_spec("activeslam.experiments.collect") is not None:
        subprocess.call(
            [sys.executable, "-m", "activeslam.collect", str(folder)],
            cwd=REPO,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            env=env,
        )
    print(
        f"[{sweep.experiment}] {sweep.folder}: {len(sweep.seeds)} seeds, exit {rc}, "
        f"{time.perf_counter() - t0:.0f} s (log: {folder / 'sweep.log'})",
        flush=True,
    )
    return rc


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument(
        "experiments", nargs="+", help=f"{', '.join(E.EXPERIMENTS)}, all, or report (rebuild only)"
    )
    ap.add_argument("--profile", default="paper", choices=("paper", "reduced"))
    ap.add_argument("--seeds", type=int, default=10, help="number of seeds (default 10)")
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument(
        "--out",
        type=Path,
        default=None,
        help="study folder (default outputs/paper_study/<profile>)",
    )
    ap.add_argument("--jobs", type=int, default=1, help="parallel jobs (hydra joblib launcher)")
    ap.add_argument(
        "--budget",
        type=int,
        default=None,
        help="rollouts per run in the optimizer comparison (default: paper 3000, "
        "reduced 1000); the references get 10x",
    )
    ap.add_argument("--optimizers", default=",".join(E.COMPARED_OPTIMIZERS))
    ap.add_argument("--reference-optimizers", default=",".join(E.REFERENCE_OPTIMIZERS))
    ap.add_argument(
        "--presets",
        default=None,
        help="comma-separated subset of an experiment's presets (e.g. the optimizer "
        "comparison on fig1_trace only); default: all",
    )
    ap.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUE",
        help="extra Hydra overrides for every job (space separated; repeatable), "
        "applied last, e.g. --set 'evaluation.runs=20 optimizer.population=50'",
    )
    ap.add_argument(
        "--tuned",
        type=Path,
        default=None,
        help="a tuned.yaml of studies/tuning/run.py: the optimizer comparison also runs each "
        "optimizer it names with its tuned values (variant <option>_tuned), beside the defaults",
    )
    ap.add_argument(
        "--force", action="store_true", help="delete and rerun sweep folders that exist"
    )
    ap.add_argument(
        "--controls",
        default=",".join(E.CONTROLS),
        help=f"controls: the negative controls to run (default all: {', '.join(E.CONTROLS)})",
    )
    ap.add_argument(
        "--rebuild",
        action="store_true",
        help="controls: rebuild the controls' reports from their folders, running nothing",
    )
    ap.add_argument(
        "--main",
        default=None,
        help="controls: comma-separated main study folders whose claims.csv the controls are "
        "set against",
    )
    args = ap.parse_args(argv)
    out = (args.out or REPO / "outputs" / "paper_study" / args.profile).resolve()
    try:
        names = list(args.experiments)
        if names == ["report"]:
            print(f"wrote {write_report(out)}")
            return 0
        if names == ["controls"]:
            return _controls(args, out)
        if "all" in names:
            names = list(E.EXPERIMENTS)
        for name in names:
            if name not in E.EXPERIMENTS:
                raise ValueError(
                    f"experiment: expected one of {', '.join(E.EXPERIMENTS)}, all "
                    f"or report, got {name!r}"
                )
        if args.seeds < 1:
            raise ValueError(f"--seeds: expected >= 1, got {args.seeds}")
        if args.jobs < 1:
            raise ValueError(f"--jobs: expected >= 1, got {args.jobs}")
        seeds = range(args.first_seed, args.first_seed + args.seeds)
        optimizers = [o for o in args.optimizers.split(",") if o]
        references = [o for o in args.reference_optimizers.split(",") if o]
        extra = _parse_set(args.set)
        presets = None if args.presets is None else [p for p in args.presets.split(",") if p]
        sweeps = []
        for name in names:
            chosen = presets
            if presets is not None and len(names) > 1:  # each experiment takes its own presets
                chosen = [p for p in presets if p in E.EXPERIMENTS[name].presets]
            sweeps += E.plan_sweeps(
                name,
                args.profile,
                seeds,
                args.budget,
                optimizers,
                references,
                extra,
                chosen,
                E.read_tuned(args.tuned) if args.tuned else None,
            )
            if E.EXPERIMENTS[name].kind == "optimizers":
                gone = E.missing_optimizers(optimizers + references)
                if gone:
                    print(
                        f"note: no conf/optimizer/ YAML for {', '.join(gone)} on this "
                        "checkout; those runs are skipped",
                        flush=True,
                    )
        out.mkdir(parents=True, exist_ok=True)
        failed = [s.folder for s in sweeps if run_sweep(s, out, args.jobs, args.force) != 0]
        report = write_report(out)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    df = load_results(out)
    bad = df[df["status"] != "ok"]
    print(f"wrote {report} ({len(df)} jobs, {len(bad)} not ok)")
    if failed or not bad.empty:
        print(
            f"{len(failed)} sweeps exited non-zero, {len(bad)} jobs failed or missing",
            file=sys.stderr,
        )
        return 1
    return 0


def _controls(args, out: Path) -> int:
    """The ``controls`` command (the module docstring); raises ``ValueError`` on bad input."""
    if not args.main:
        raise ValueError("--main: controls needs the main study folders (comma-separated)")
    main = [Path(m).resolve() for m in args.main.split(",") if m]
    chosen = [c for c in args.controls.split(",") if c]
    unknown = [c for c in chosen if c not in E.CONTROLS]
    if unknown:
        raise ValueError(
            f"--controls: {', '.join(unknown)} unknown (expected some of {', '.join(E.CONTROLS)})"
        )
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    failed = 0
    for name in chosen:
        folder = out / name
        folder.mkdir(parents=True, exist_ok=True)
        if not args.rebuild:
            sweeps = E.control_sweeps(E.CONTROLS[name], args.profile, seeds, _parse_set(args.set))
            failed += sum(run_sweep(s, folder, args.jobs, args.force) != 0 for s in sweeps)
        print(f"wrote {write_report(folder)}", flush=True)
    print(f"wrote {write_controls_report(out, main)}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
