"""The track calibration study: the paper's experiment set for candidate physical settings on a
few seeds, summarised one JSON line per candidate and seed (``models/pioneer_at/README.md``
records what was tried and why).

    python -m experiments.calibration_study candidates.json --seeds 1,2,3 --out study.jsonl

``candidates.json`` is a list of {"name": ..., "set": {KEY: VALUE, ...}} (the keys of
``rover-sim reproduce --set``). Each line holds the claims at every calibration level, Table II,
and the mechanism's means; lines already in ``--out`` are skipped (resume). A candidate's seeds
run together on one executor (``--executor local|ray``, the engine a reproduction and a sweep
run on), so the cores stay busy to the end of its last run.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

from experiments.claims import check_claims
from experiments.evaluation import CalibrationLevel
from experiments.reproduce import at_level, reproduce_cases
from rover_sim.config import RunConfig


def study_candidate(overrides: dict, seeds: list[int], *, jobs: int | None = None,
                    executor=None, smoke: bool = False) -> dict[int, dict]:
    """One candidate on every seed, all its runs on one executor (``reproduce_cases``, the
    engine a reproduction runs on): seed -> claims per level, Table II per level, mechanism
    means."""
    base = RunConfig().with_overrides(overrides)
    cases = {f"seed_{seed}/": (seed, base) for seed in seeds}
    tmp = Path(tempfile.mkdtemp(prefix="rover_study_"))
    try:
        done = reproduce_cases(cases, tmp, jobs=jobs, quiet=True, smoke=smoke,
                               executor=executor)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return {data["seed"]: _summary({**data, "jobs": jobs}) for data in done.values()}


def _summary(data: dict) -> dict:
    out = {"seed": data["seed"], "wall_time_s": data["wall_time_s"], "levels": {}}
    for level in CalibrationLevel:
        view = at_level(data, level)
        claims = check_claims(view)
        out["levels"][str(level)] = {
            "claims": {c["id"]: c["holds"] for c in claims},
            "details": {c["id"]: c["detail"] for c in claims},
            "table2": {c: t["rms_mm"] for c, t in view["table2"].items()}}
    rows = data["table1"] + data["table2_runs"]
    wind = [r for r in rows if r["path"] == "winding"]
    straight = [r for r in rows if r["path"] == "straight"]
    out["mechanism"] = {
        f"{k}_{name}": float(np.nanmean([r[k] for r in sel]))
        for name, sel in (("winding", wind), ("straight", straight))
        for k in ("over_count", "one_slips_other_tracks", "front_back_slip_correlation",
                  "s_left", "s_right")}
    out["not_stopped"] = [r["name"] for r in rows if r["status"] != "stopped"]
    return out


def _seeds(text: str) -> list[int]:
    try:
        seeds = [int(s) for s in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"a comma list of seeds, got {text!r}") from None
    if len(set(seeds)) != len(seeds) or min(seeds) < 0:
        raise argparse.ArgumentTypeError(f"distinct seeds >= 0, got {text!r}")
    return seeds


def _candidates(data) -> list[dict]:
    """``data`` if it is a list of {"name": str, "set": {KEY: VALUE}} (the module doc), else a
    ValueError naming the first entry that is not."""
    if not isinstance(data, list):
        raise ValueError(f"a list of {{\"name\": ..., \"set\": {{...}}}}, got a "
                         f"{type(data).__name__}")
    for k, cand in enumerate(data):
        if not (isinstance(cand, dict) and isinstance(cand.get("name"), str)
                and isinstance(cand.get("set"), dict)):
            raise ValueError(f"entry {k} is not {{\"name\": str, \"set\": {{KEY: VALUE}}}}: "
                             f"{json.dumps(cand)[:80]}")
    return data


def main(argv: list[str] | None = None) -> int:
    from experiments.executors import make_executor

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("candidates", type=Path)
    p.add_argument("--seeds", type=_seeds, default=[1, 2, 3])
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--jobs", type=int, default=None)
    p.add_argument("--executor", choices=("local", "ray"), default="local")
    p.add_argument("--address", default=None, help="a Ray cluster's address")
    p.add_argument("--smoke", action="store_true", help="the reproduction's few fast runs")
    args = p.parse_args(argv)
    try:
        candidates = _candidates(json.loads(args.candidates.read_text()))
        done = set()
        if args.out.exists():
            for line in args.out.read_text().splitlines():
                rec = json.loads(line)
                done.add((rec["name"], rec["seed"]))
    except (OSError, ValueError, KeyError, TypeError) as exc:
        p.error(f"cannot read the candidates or --out: {exc}")
    executor = make_executor(args.executor, args.jobs, args.address)
    try:
        for cand in candidates:
            seeds = [s for s in args.seeds if (cand["name"], s) not in done]
            if seeds:
                _study(cand, seeds, args, executor)
    finally:
        executor.close()
    return 0


def _study(cand: dict, seeds: list[int], args: argparse.Namespace, executor) -> None:
    """Study one candidate on ``seeds``, one line per seed appended to ``args.out``."""
    try:
        found = study_candidate(cand["set"], seeds, jobs=args.jobs, executor=executor,
                                smoke=args.smoke)
        recs = [{"name": cand["name"], "set": cand["set"], **found[s]} for s in seeds]
    except ValueError as exc:
        recs = [{"name": cand["name"], "set": cand["set"], "seed": s, "error": str(exc)}
                for s in seeds]
    with args.out.open("a") as f:
        for rec in recs:
            f.write(json.dumps(rec) + "\n")
    for rec in recs:
        held = rec.get("levels", {})
        print(cand["name"], rec["seed"],
              {lv: "".join("1" if v else "." for v in x["claims"].values())
               for lv, x in held.items()} or rec.get("error"), file=sys.stderr, flush=True)


if __name__ == "__main__":
    sys.exit(main())
