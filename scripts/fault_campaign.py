"""The bad-input and fault campaign of issue 10, as a script printing its figures.

    python scripts/fault_campaign.py [--fuzz-data 600] [--fuzz-opensim 600] [--fuzz-stores 400]
                                     [--no-kill] [--json]
    python scripts/fault_campaign.py --hostile [--classes sql,paths,...] [--sigterms 12] [--json]

Parts (all seeded, all on temporary copies; the real data is only read):
1. fuzz — mutated REAL inputs (trials.csv, the raw CSVs, a real trial as OpenSim .mot/.sto, the
   numbers of a `trial_from_opensim` call) and mutated copies of a SYNTHETIC store (bytes and SQL),
   with a writer over every 4th mutated store (tests/fuzzing.py);
2. hand-made — every bad-store kind (tests/bad_stores.py) × every `solver` command taking --db
   (plus `db info --check`/`--json`), run in-process, and the issue's "silent garbage" inputs;
3. kill — `solver build-db` (one subject, one condition, 100 frames, 2 workers) killed with
   SIGKILL/SIGTERM during the solve and during the write, and a second writer during a build.

4. hostile (issue 23; ``--hostile`` runs only these): per class — sql (hostile identifiers in a
   store), paths (FIFO, devices, sockets, links, hard links, planted lock files, 0444, long names,
   two writers through a link and its target), tamper (checksums deleted or re-versioned, rows and
   views altered; --check, report/reproduce warnings and --strict, the app's warning, writers with
   and without --force), signals (SIGTERM at random moments of builds and of start-up), dask
   (scheduler addresses on loopback only, a worker killed mid-build), numbers (1e308, odd number
   text, colliding limits), osim (implausible .osim models, OpenSim's log vs --json), app (a writer
   holding the lock, a store replaced while open). scripts/hostile_campaign.py.

Prints: inputs tried, clean refusals, accepted (in range), silent acceptances, tracebacks, hangs,
stores lost (a writer that replaced or changed a store it should have kept), and for the kill
scenarios: previous store byte-identical, orphaned workers, files left behind.
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import io
import json
import math
import signal
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))

import fuzzing  # noqa: E402
from bad_stores import KINDS, can_deny_reading, holding, make_bad_store  # noqa: E402
from synthetic_store import build_synthetic_store  # noqa: E402


def hand_made(data_dir: Path, work: Path, stats: fuzzing.Stats) -> None:
    from exopareto.cli import main

    sys.path.insert(0, str(REPO / "tests" / "cli"))
    from test_bad_stores import EXTRA, WRITERS, db_commands  # the same walk as the test

    good = build_synthetic_store(work / "good" / "good.duckdb", extra_sources=("reference",))
    for kind in KINDS:
        if kind == "unreadable" and not can_deny_reading():
            continue
        p = make_bad_store(kind, work / "bad" / kind, good)
        before = p.read_bytes() if p.is_file() else None
        with holding(kind, p):
            for cmd in db_commands():
                name = " ".join(cmd)
                for extra in ([], ["--check"], ["--json"]) if name == "db info" else ([],):
                    argv = list(cmd) + ["--db", str(p)] + EXTRA.get(name, []) + extra
                    if name in WRITERS:
                        argv += ["--data", str(data_dir)]
                    if name == "figures":   # --out is required (as in tests/cli/test_bad_stores.py)
                        argv += ["--out", str(work / "figures" / kind)]
                    out, err = io.StringIO(), io.StringIO()
                    try:
                        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
                            rc = main(argv)
                    except BaseException as exc:  # noqa: BLE001
                        stats.add(fuzzing.Outcome("traceback", f"cli {name}", kind, repr(exc)[:200]))
                        continue
                    lines = [ln for ln in err.getvalue().splitlines() if ln.startswith("error:")]
                    kindout = "refused" if rc == 2 and len(lines) == 1 else ("accepted" if rc in (0, 1) else "traceback")
                    stats.add(fuzzing.Outcome(kindout, f"cli {name}", kind, (lines or [""])[0][:200]))
        if before is not None and kind not in ("wal_garbage", "empty", "foreign_blank") and p.read_bytes() != before:
            stats.add(fuzzing.Outcome("lost", "cli writers", kind, "the bad store was modified"))

    # the "silent garbage" inputs, each must be refused
    from exopareto.datasets import bonab2021, opensim
    from exopareto.solver.grid import check_grid_size, parse_limits
    from exopareto.solver.simulate import SolverOptions

    t = bonab2021.load_trials(data_dir, n_frames=200)[0]
    ik, idf = fuzzing.write_real_opensim(t, work / "os")
    dur = t.cycle_duration_s
    base = dict(start_s=dur, end_s=2 * dur, subject_id="lab", trial=1, condition=t.condition,
                body_mass_kg=t.body_mass_kg, toe_off_s=dur * (1 + t.toe_off_pct / 100), n_frames=200)
    rad = fuzzing.write_real_opensim(t, work / "os_rad")
    txt = rad[0].read_text().splitlines()
    hdr = txt.index("endheader") + 2
    for i in range(hdr, len(txt)):
        c = txt[i].split("\t")
        txt[i] = "\t".join([c[0]] + [repr(math.radians(float(v))) for v in c[1:]])
    rad[0].write_text("\n".join(txt) + "\n")
    cases = {
        "--fopt nan": lambda: SolverOptions(actuator_optimal_force_nm=math.nan),
        "--fopt inf": lambda: SolverOptions(actuator_optimal_force_nm=math.inf),
        "--ropt 0": lambda: SolverOptions(reserve_optimal_force_nm=0.0),
        "--limits 1:20000:1": lambda: check_grid_size(parse_limits("1:20000:1"), 42),
        "radians in a .mot with inDegrees=yes": lambda: opensim.trial_from_opensim(rad[0], rad[1], **base),
        "body mass 0.001 kg": lambda: opensim.trial_from_opensim(ik, idf, **dict(base, body_mass_kg=0.001)),
        "body mass 1e308 kg": lambda: opensim.trial_from_opensim(ik, idf, **dict(base, body_mass_kg=1e308)),
        "0.15 s gait cycle": lambda: opensim.trial_from_opensim(ik, idf, **dict(base, end_s=dur + 0.15, toe_off_s=None)),
        "window of two cycles": lambda: opensim.trial_from_opensim(ik, idf, **dict(base, start_s=0.0, end_s=2 * dur,
                                                                                  toe_off_s=dur * t.toe_off_pct / 100)),
        "--toe-off-s nan": lambda: opensim.trial_from_opensim(ik, idf, **dict(base, toe_off_s=math.nan)),
    }
    for name, fn in cases.items():
        stats.add(fuzzing._classify(fn, "hand-made input", name, lambda r: "accepted", 30.0, known=(ValueError,)))


def kill_scenarios(data_dir: Path, work: Path) -> list[dict]:
    sys.path.insert(0, str(REPO / "tests" / "solver"))
    import test_kill as k

    out = []
    from exopareto import store

    for phase in ("solve", "write"):
        for sig in (signal.SIGKILL, signal.SIGTERM):
            folder = work / f"kill_{phase}_{sig.name}"
            folder.mkdir(parents=True)
            prev = build_synthetic_store(folder / "prev.duckdb", extra_sources=("reference",))
            before = hashlib.sha256(prev.read_bytes()).hexdigest()
            proc = k._start_build(prev, data_dir)
            if phase == "solve":
                workers = k._wait_for(lambda: len(k._children(proc.pid)) >= 2 and k._children(proc.pid), 120, "workers")
            else:
                workers = []
                tmp = prev.with_name(f".{prev.name}.tmp-{proc.pid}")
                k._wait_for(tmp.exists, 180, "the temporary store")
                workers = k._children(proc.pid)
            proc.send_signal(sig)
            rc = proc.wait(60)
            time.sleep(1.0)
            orphans = [w for w in workers if k._alive(w)]
            identical = hashlib.sha256(prev.read_bytes()).hexdigest() == before
            left = k._leftovers(prev)
            cleaned = None
            if left:
                r = subprocess.run([sys.executable, "-m", "exopareto.cli", "import-reference", "--db", str(prev),
                                    "--data", str(data_dir), "--no-cross-check"], capture_output=True, text=True)
                cleaned = r.returncode == 0 and k._leftovers(prev) == []
            out.append({"scenario": f"{sig.name} during the {phase}", "exit": rc, "store_identical": identical,
                        "orphan_workers": len(orphans), "left_right_after": left,
                        "removed_by_next_writer": cleaned,
                        "being_rebuilt_after": store.is_being_rebuilt(prev)})
    folder = work / "concurrent"
    folder.mkdir()
    prev = build_synthetic_store(folder / "prev.duckdb", extra_sources=("reference",))
    proc = k._start_build(prev, data_dir)
    k._wait_for(lambda: store.is_being_rebuilt(prev), 120, "the lock")
    r = subprocess.run([sys.executable, "-m", "exopareto.cli", "import-reference", "--db", str(prev),
                        "--data", str(data_dir), "--no-cross-check"], capture_output=True, text=True)
    o, e = proc.communicate(timeout=600)
    info = store.store_info(prev)
    out.append({"scenario": "second writer during a build", "second_writer_exit": r.returncode,
                "second_writer_message": r.stderr.strip()[:160], "build_exit": proc.returncode,
                "sources_after": {s: sum(n for c in v.values() for n in c.values())
                                  for s, v in info["simulations"].items()},
                "left": k._leftovers(prev)})
    return out


HOSTILE_CLASSES = ("sql", "paths", "tamper", "signals", "dask", "numbers", "osim", "app")


def hostile(data_dir: Path, work: Path, classes, sigterms: int, seed: int, outcomes: Path | None = None) -> dict:
    """The issue-23 classes (scripts/hostile_campaign.py); {class: summary}. ``outcomes``: a file
    that gets every outcome (one JSON object a line: class, kind, target, input, detail)."""
    sys.path.insert(0, str(REPO / "scripts"))
    import hostile_campaign as hc

    good = build_synthetic_store(work / "hgood" / "good.duckdb", extra_sources=("reference",))
    osim = REPO.parent / "shared" / "datasets" / "opensim_gait10dof18musc" / "model" / "subject01.osim"
    out = {}
    for cls in classes:
        st = fuzzing.Stats()
        folder = work / f"h_{cls}"
        folder.mkdir(parents=True)
        t0 = time.perf_counter()
        if cls == "sql":
            hc.cls_sql(good, folder, data_dir, st)
        elif cls == "paths":
            hc.cls_paths(good, folder, data_dir, st)
        elif cls == "tamper":
            hc.cls_tamper(good, folder, st)
        elif cls == "signals":
            hc.cls_signals(good, folder, data_dir, st, sigterms, max(4, sigterms // 2), seed)
        elif cls == "dask":
            hc.cls_dask(good, folder, data_dir, st, killed_worker=True)
        elif cls == "numbers":
            hc.cls_numbers(good, folder, st)
        elif cls == "osim":
            hc.cls_osim(folder, osim, st)
        elif cls == "app":
            hc.cls_app(good, folder, st)
        c = st.counts
        out[cls] = {"inputs": len(st.outcomes) - c["sql"] - c["lost"], "refused": c["refused"], "accepted": c["accepted"],
                    "silent_acceptances": c["silent"], "tracebacks": c["traceback"], "hangs": c["hang"],
                    "stores_lost": c["lost"], "sql_executed": c["sql"], "elapsed_s": round(time.perf_counter() - t0, 1),
                    "by_target": {t: dict(Counter(o.kind for o in st.outcomes if o.target == t))
                                  for t in dict.fromkeys(o.target for o in st.outcomes)},
                    "findings": [o.__dict__ for o in st.outcomes if o.kind in ("silent", "traceback", "hang", "lost", "sql")][:12]}
        if outcomes is not None:
            with outcomes.open("a") as f:
                for o in st.outcomes:
                    f.write(json.dumps({"class": cls, **o.__dict__}) + "\n")
    return out


def main_hostile(args) -> int:
    classes = [c for c in (args.classes.split(",") if args.classes else HOSTILE_CLASSES) if c]
    unknown = [c for c in classes if c not in HOSTILE_CLASSES]
    if unknown:
        print(f"--classes: unknown {unknown}; known {HOSTILE_CLASSES}", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="exopareto-hostile-") as tmp:
        if args.outcomes is not None:
            args.outcomes.write_text("")
        res = hostile(args.data, Path(tmp), classes, args.sigterms, args.seed, args.outcomes)
    keys = ("inputs", "refused", "accepted", "silent_acceptances", "tracebacks", "hangs", "stores_lost", "sql_executed")
    total = {k: sum(r[k] for r in res.values()) for k in keys}
    if args.json:
        print(json.dumps({"classes": res, "total": total, "elapsed_s": round(time.perf_counter() - t0, 1)}, indent=2))
    else:
        print(f"{'class':9s} " + " ".join(f"{k:>12s}" for k in keys) + "   seconds")
        for cls, r in res.items():
            print(f"{cls:9s} " + " ".join(f"{r[k]:12d}" for k in keys) + f"   {r['elapsed_s']:.0f}")
        print(f"{'TOTAL':9s} " + " ".join(f"{total[k]:12d}" for k in keys) +
              f"   {time.perf_counter() - t0:.0f}")
        for cls, r in res.items():
            for f in r["findings"]:
                print(f"FINDING {cls}: {f}")
    bad = sum(total[k] for k in ("silent_acceptances", "tracebacks", "hangs", "stores_lost", "sql_executed"))
    return 1 if bad else 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=REPO.parent / "shared" / "datasets" / "bonab2021")
    ap.add_argument("--fuzz-data", type=int, default=600)
    ap.add_argument("--fuzz-opensim", type=int, default=600)
    ap.add_argument("--fuzz-stores", type=int, default=400)
    ap.add_argument("--seed", type=int, default=10)
    ap.add_argument("--no-kill", action="store_true")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--hostile", action="store_true", help="run only the issue-23 classes (part 4)")
    ap.add_argument("--classes", help=f"comma list of hostile classes (default all: {','.join(HOSTILE_CLASSES)})")
    ap.add_argument("--sigterms", type=int, default=12, help="SIGTERMs sent to builds (class signals; "
                    "plus a quarter as many SIGINTs, SIGTERMs to import-reference, half as many at start-up)")
    ap.add_argument("--outcomes", type=Path, help="write every hostile outcome to this file (JSON lines)")
    args = ap.parse_args()
    if args.hostile:
        return main_hostile(args)
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="exopareto-faults-") as tmp:
        work = Path(tmp)
        fz = fuzzing.Stats()
        fuzzing.fuzz_data_files(args.data, work / "data", args.fuzz_data, args.seed, fz)
        fuzzing.fuzz_opensim(args.data, work / "opensim", args.fuzz_opensim, args.seed + 1, fz)
        good = build_synthetic_store(work / "g" / "good.duckdb", extra_sources=("reference",))
        fuzzing.fuzz_stores(good, work / "stores", args.fuzz_stores, args.seed + 2, fz, write_every=4)
        hm = fuzzing.Stats()
        hand_made(args.data, work / "hand", hm)
        kills = [] if args.no_kill else kill_scenarios(args.data, work / "kill")
    report = {"fuzz": fz.summary(), "hand_made": hm.summary(), "kill": kills,
              "findings": [o.__dict__ for o in fz.findings() + hm.findings()][:20],
              "elapsed_s": round(time.perf_counter() - t0, 1)}
    allc = {k: report["fuzz"][k] + report["hand_made"][k]
            for k in ("inputs", "refused", "accepted", "silent_acceptances", "tracebacks", "hangs", "stores_lost")}
    allc["stores_lost"] += sum(1 for s in kills if s.get("store_identical") is False)
    report["total"] = allc
    if args.json:
        print(json.dumps(report, indent=2, default=str))
    else:
        print(f"fuzz:       {json.dumps(report['fuzz'])}")
        print(f"hand-made:  {json.dumps(report['hand_made'])}")
        for s in kills:
            print(f"kill:       {json.dumps(s)}")
        print(f"TOTAL       {json.dumps(allc)}  ({report['elapsed_s']} s)")
        for f in report["findings"]:
            print(f"FINDING     {f}")
    bad = allc["silent_acceptances"] + allc["tracebacks"] + allc["hangs"] + allc["stores_lost"]
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
