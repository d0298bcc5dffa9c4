"""Seeded fuzzing of the input readers and the store opener (a helper module, not a test file).

Used by tests/datasets/test_fuzz.py (a few hundred cases, in CI) and scripts/fault_campaign.py
(the full campaign). Each case mutates one REAL input file (a copy of the bonab2021 CSVs, or a
real trial written as OpenSim ``.mot``/``.sto``) or a copy of a SYNTHETIC store
(tests/synthetic_store.py), runs the reader, and classifies the outcome:

- ``refused``: a clean one-line :class:`DataError` / ``StoreError`` (naming the file);
- ``accepted``: the reader returned, and every output lies in the documented ranges
  (docs/data.md; for stores: the content equals the original or a check reports the damage);
- ``silent``: accepted, but an output is outside the documented ranges (or a store's content
  changed without any check noticing) — a finding;
- ``traceback``: any other exception — a finding;
- ``hang``: no answer within the time limit — a finding;
- ``lost``: a writer over the mutated store succeeded but rows of the previous store are gone.
"""

from __future__ import annotations

import math
import random
import shutil
import signal
import time
import traceback
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

SPECIAL_TOKENS = ("", " ", "nan", "NaN", "inf", "-inf", "1e308", "-1e308", "1e-308", "0", "-0", "abc", "1,5",
                  "0x10", "1e", "--1", "∞", "١٢", "None", "null", "'3'", "3.0.1", "1_000", "+7", "9" * 400)
SCALES = (1000.0, 1e-3, math.pi / 180, 180 / math.pi, -1.0, 1 / 80, 80.0, 0.0, 10.0)


class Hang(Exception):
    pass


@dataclass
class Outcome:
    kind: str          # refused | accepted | silent | traceback | hang | lost
    target: str
    mutation: str
    detail: str = ""


@dataclass
class Stats:
    outcomes: list[Outcome] = field(default_factory=list)

    def add(self, o: Outcome) -> None:
        self.outcomes.append(o)

    @property
    def counts(self) -> Counter:
        return Counter(o.kind for o in self.outcomes)

    def findings(self) -> list[Outcome]:
        return [o for o in self.outcomes if o.kind in ("silent", "traceback", "hang", "lost")]

    def summary(self) -> dict:
        c = self.counts
        return {"inputs": len(self.outcomes), "refused": c["refused"], "accepted": c["accepted"],
                "silent_acceptances": c["silent"], "tracebacks": c["traceback"], "hangs": c["hang"],
                "stores_lost": c["lost"],
                "by_target": dict(Counter(o.target for o in self.outcomes))}


# ------------------------------------------------------------------------------------------------
# text mutations


def _split(line: str) -> tuple[list[str], str]:
    sep = "," if "," in line else "\t"
    return line.split(sep), sep


def mutate_text(text: str, rng: random.Random, *, header_lines: int = 1) -> tuple[str, str]:
    """One random mutation of a delimited text file; returns (new text, description)."""
    lines = text.split("\n")
    body = [i for i in range(header_lines, len(lines)) if lines[i].strip()]
    op = rng.randrange(17)
    if not body:
        return "", "empty"
    i = rng.choice(body)
    cells, sep = _split(lines[i])
    j = rng.randrange(len(cells))
    if op <= 3:
        tok = rng.choice(SPECIAL_TOKENS)
        cells[j] = tok
        lines[i] = sep.join(cells)
        return "\n".join(lines), f"cell line {i + 1} col {j} := {tok[:12]!r}"
    if op <= 5:
        k = rng.choice(SCALES)
        try:
            cells[j] = repr(float(cells[j]) * k)
        except ValueError:
            cells[j] = "x"
        lines[i] = sep.join(cells)
        return "\n".join(lines), f"cell line {i + 1} col {j} ×{k:.4g}"
    if op == 6:   # a whole column scaled (units: radians, per kg, mm)
        k = rng.choice(SCALES)
        for r in body:
            cs, sp = _split(lines[r])
            if j < len(cs):
                try:
                    cs[j] = repr(float(cs[j]) * k)
                except ValueError:
                    pass
                lines[r] = sp.join(cs)
        return "\n".join(lines), f"column {j} ×{k:.4g}"
    if op == 7:
        del lines[i]
        return "\n".join(lines), f"delete line {i + 1}"
    if op == 8:
        lines.insert(i, lines[i])
        return "\n".join(lines), f"duplicate line {i + 1}"
    if op == 9:
        k = rng.choice(body)
        lines[i], lines[k] = lines[k], lines[i]
        return "\n".join(lines), f"swap lines {i + 1} {k + 1}"
    if op == 10:
        cut = rng.randrange(len(text) + 1)
        return text[:cut], f"truncate at {cut}"
    if op == 11:
        pos = rng.randrange(len(text) + 1)
        junk = "".join(chr(rng.randrange(0, 0x3000)) for _ in range(rng.randrange(1, 12)))
        return text[:pos] + junk + text[pos:], f"insert {len(junk)} chars at {pos}"
    if op == 12:
        if len(cells) > 1:
            del cells[j]
        else:
            cells.append("1")
        lines[i] = sep.join(cells)
        return "\n".join(lines), f"cell count changed line {i + 1}"
    if op == 13:
        hl = rng.randrange(max(1, header_lines))
        hc, hs = _split(lines[hl])
        hc[rng.randrange(len(hc))] = "renamed"
        lines[hl] = hs.join(hc)
        return "\n".join(lines), f"header line {hl + 1} renamed"
    if op == 14:
        return "\ufeff" + text.replace("\n", "\r\n"), "BOM + CRLF"
    if op == 15:
        return "", "empty file"
    return text.replace(sep, ";" if sep == "," else " ", rng.randrange(1, 50)), "separator changed"


def mutate_bytes(data: bytes, rng: random.Random) -> tuple[bytes, str]:
    """One random byte-level mutation (flip, zero a block, truncate, append, random file)."""
    op = rng.randrange(6)
    b = bytearray(data)
    if op == 0 and b:
        for _ in range(rng.randrange(1, 16)):
            b[rng.randrange(len(b))] ^= 1 << rng.randrange(8)
        return bytes(b), "bit flips"
    if op == 1 and b:
        start = rng.randrange(len(b))
        n = rng.choice((16, 512, 4096, 262144))
        b[start:start + n] = bytes(min(n, len(b) - start))
        return bytes(b), f"zeroed {n} bytes at {start}"
    if op == 2:
        cut = rng.randrange(len(b) + 1)
        return bytes(b[:cut]), f"truncated at {cut}"
    if op == 3:
        return bytes(b) + bytes(rng.getrandbits(8) for _ in range(rng.randrange(1, 5000))), "garbage appended"
    if op == 4:
        return bytes(rng.getrandbits(8) for _ in range(rng.randrange(0, 70000))), "random file"
    start = rng.randrange(max(1, len(b)))
    b[start:start + 8] = bytes(rng.getrandbits(8) for _ in range(8))
    return bytes(b), f"8 random bytes at {start}"


# ------------------------------------------------------------------------------------------------
# oracles: the documented ranges (docs/data.md)


def trial_out_of_range(t) -> str | None:
    """Why a loaded trial violates the documented ranges, or None."""
    from exopareto.datasets import plausibility as P
    from exopareto.datasets.bonab2021 import ANGLE_RANGE_DEG

    arrays = ("hip_flexion_rad", "knee_angle_rad", "hip_flexion_speed_rad_s", "knee_angle_speed_rad_s",
              "hip_moment_nm", "knee_moment_nm", "gait_pct")
    for a in arrays:
        if not np.all(np.isfinite(getattr(t, a))):
            return f"{a} not finite"
    lo, hi = P.BODY_MASS_RANGE_KG
    if not lo <= t.body_mass_kg <= hi:
        return f"body mass {t.body_mass_kg}"
    lo, hi = P.CYCLE_DURATION_RANGE_S
    if not lo <= t.cycle_duration_s <= hi:
        return f"cycle duration {t.cycle_duration_s}"
    if not t.toe_off_estimated:
        lo, hi = P.TOE_OFF_PLAUSIBLE_PCT
        if not lo <= t.toe_off_pct <= hi:
            return f"toe-off {t.toe_off_pct}"
    for joint, a, m in (("hip", "hip_flexion_rad", "hip_moment_nm"), ("knee", "knee_angle_rad", "knee_moment_nm")):
        deg = np.rad2deg(getattr(t, a))
        if np.ptp(deg) < P.MIN_RANGE_OF_MOTION_DEG[joint]:
            return f"{joint} range of motion {np.ptp(deg):.3g}°"
        # the smoothed series may overshoot the raw-sample bounds a little at sharp features
        lo, hi = ANGLE_RANGE_DEG[joint]
        if deg.min() < lo - 10 or deg.max() > hi + 10:
            return f"{joint} angle {deg.min():.3g}…{deg.max():.3g}°"
        peak = float(np.max(np.abs(getattr(t, m)))) / t.body_mass_kg
        lo, hi = P.PEAK_MOMENT_RANGE_NM_PER_KG
        if not lo * 0.8 <= peak <= hi * 1.2:
            return f"{joint} moment {peak:.3g} N·m/kg"
    if P.count_cycles(t.hip_flexion_rad) != 1:
        return "not one gait cycle"
    return None


def _run(fn, timeout_s: float):
    """Call fn() with an alarm (SIGALRM) after timeout_s; raises Hang."""
    def on_alarm(signum, frame):
        raise Hang()
    old = signal.signal(signal.SIGALRM, on_alarm)
    signal.setitimer(signal.ITIMER_REAL, timeout_s)
    try:
        return fn()
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def _classify(fn, target: str, mutation: str, oracle, timeout_s: float, known=()) -> Outcome:
    from exopareto.datasets.errors import DataError
    from exopareto.store import StoreError

    try:
        result = _run(fn, timeout_s)
    except Hang:
        return Outcome("hang", target, mutation)
    except (DataError, StoreError) as exc:
        msg = str(exc)
        if "\n" in msg.strip():
            return Outcome("traceback", target, mutation, f"multi-line message: {msg[:200]}")
        return Outcome("refused", target, mutation, msg[:200])
    except known as exc:   # noqa: B030 - expected clean errors of the API under test
        return Outcome("refused", target, mutation, f"{type(exc).__name__}: {exc}"[:200])
    except Exception:  # noqa: BLE001 - this is what the fuzzer looks for
        return Outcome("traceback", target, mutation, traceback.format_exc(limit=3)[-600:])
    why = oracle(result)
    return Outcome("silent" if why else "accepted", target, mutation, why or "")


# ------------------------------------------------------------------------------------------------
# the campaigns


def fuzz_data_files(data_dir: Path, work: Path, n_cases: int, seed: int, stats: Stats, timeout_s: float = 20.0) -> None:
    """Mutate trials.csv and the raw CSVs of a copy of the real data; load and classify."""
    from exopareto.datasets import bonab2021

    rng = random.Random(seed)
    root = work / "bonab2021"
    (root / "raw").mkdir(parents=True, exist_ok=True)
    originals = {"trials.csv": (data_dir / "trials.csv").read_text()}
    for f in sorted((data_dir / "raw").glob("*.csv")):
        originals[f"raw/{f.name}"] = f.read_text()
    for name, text in originals.items():
        (root / name).write_text(text)
    names = list(originals)
    for _ in range(n_cases):
        name = "trials.csv" if rng.random() < 0.35 else rng.choice(names[1:])
        new, what = mutate_text(originals[name], rng, header_lines=1 if name == "trials.csv" else 0)
        (root / name).write_text(new)

        def load():
            # the mutated file's own reader first (what load_trials calls first for it); the whole
            # load only when that accepts it — same outcome, 10–20× faster for refused cases
            if name == "trials.csv":
                bonab2021.load_trial_table(root)
            else:
                joint, qty = Path(name).stem.split("_")[1:]
                bonab2021.read_raw_csv(root / name, joint=joint, quantity=qty)
            return bonab2021.load_trials(root)

        try:
            stats.add(_classify(load, name, what,
                                lambda trials: next((f"{t.key}: {w}" for t in trials
                                                     if (w := trial_out_of_range(t))), None), timeout_s))
        finally:
            (root / name).write_text(originals[name])


def write_real_opensim(trial, folder: Path, cycles: int = 3) -> tuple[Path, Path]:
    """A REAL trial repeated ``cycles`` times as OpenSim .mot (degrees) and .sto (N·m)."""
    from exopareto.datasets import opensim

    dur, n = trial.cycle_duration_s, trial.n_frames
    time_s = np.arange(cycles * n + 1) * dur / n
    idx = np.arange(cycles * n + 1) % n
    folder.mkdir(parents=True, exist_ok=True)
    ik = opensim.write_storage(folder / "ik.mot", time_s, {
        "hip_flexion_r": np.rad2deg(trial.hip_flexion_rad)[idx], "knee_angle_r": np.rad2deg(trial.knee_angle_rad)[idx]},
        in_degrees=True)
    idf = opensim.write_storage(folder / "id.sto", time_s, {
        "hip_flexion_r_moment": trial.hip_moment_nm[idx], "knee_angle_r_moment": trial.knee_moment_nm[idx]},
        in_degrees=False)
    return ik, idf


def fuzz_opensim(data_dir: Path, work: Path, n_cases: int, seed: int, stats: Stats, timeout_s: float = 20.0) -> None:
    """Mutate a real trial's .mot/.sto (and the call's numbers); run trial_from_opensim."""
    from exopareto.datasets import bonab2021, opensim

    rng = random.Random(seed)
    trials = bonab2021.load_trials(data_dir, n_frames=200)
    for case in range(n_cases):
        t = trials[rng.randrange(len(trials))]
        folder = work / f"os{case % 4}"
        ik, idf = write_real_opensim(t, folder)
        dur = t.cycle_duration_s
        kw = dict(start_s=dur, end_s=2 * dur, subject_id="lab", trial=1, condition=t.condition,
                  body_mass_kg=t.body_mass_kg, toe_off_s=dur * (1 + t.toe_off_pct / 100), n_frames=200)
        r = rng.random()
        if r < 0.3:   # mutate the call: numbers a user might type
            key = rng.choice(["start_s", "end_s", "body_mass_kg", "toe_off_s"])
            val = rng.choice([math.nan, math.inf, -1.0, 0.0, 1e308, 0.001, kw[key] * rng.choice(SCALES),
                              kw[key] + rng.uniform(-1, 1)])
            kw[key] = val
            what, target = f"{key} := {val!r}", "trial_from_opensim()"
        else:
            path = ik if r < 0.65 else idf
            text = path.read_text()
            hdr = text.split("\n").index("endheader") + 2
            new, what = mutate_text(text, rng, header_lines=hdr)
            if rng.random() < 0.1:
                new = new.replace("inDegrees=yes", "inDegrees=no")
                what += " + inDegrees=no"
            path.write_text(new)
            target = path.name
        stats.add(_classify(lambda: opensim.trial_from_opensim(ik, idf, **kw), target, what, trial_out_of_range,
                            timeout_s))


def fuzz_stores(good: Path, work: Path, n_cases: int, seed: int, stats: Stats, *, write_every: int = 4,
                timeout_s: float = 30.0) -> None:
    """Mutate copies of a good store (bytes or SQL); open, inspect, verify and (some) write over them."""
    import duckdb
    from bad_stores import dump

    from exopareto import store

    from exopareto.store.integrity import exopareto_objects

    exo_tables = exopareto_objects()[0]

    def exo_dump(db):
        return [(t, rows) for t, rows in dump(db) if t in exo_tables]

    rng = random.Random(seed)
    work.mkdir(parents=True, exist_ok=True)
    reference = exo_dump(good)
    data = good.read_bytes()
    for case in range(n_cases):
        p = work / f"store{case % 3}.duckdb"
        for f in p.parent.glob(p.name + "*"):
            f.unlink()
        if rng.random() < 0.6:
            new, what = mutate_bytes(data, rng)
            p.write_bytes(new)
        else:
            p.write_bytes(data)
            con = duckdb.connect(str(p))
            op = rng.randrange(7)
            sql = [
                ("UPDATE schema_info SET value = ? WHERE key = 'schema_version'", [rng.choice(SPECIAL_TOKENS)]),
                ("DROP TABLE profiles", None),
                ("DROP VIEW v_simulations", None),
                ("UPDATE simulations SET metabolic_w_per_kg = metabolic_w_per_kg + ? WHERE sim_id = "
                 "(SELECT min(sim_id) FROM simulations)", [rng.choice([1e-9, 1.0, -3.0])]),
                ("DELETE FROM profiles WHERE sim_id = (SELECT max(sim_id) FROM profiles)", None),
                ("CREATE TABLE user_notes AS SELECT 1 AS a", None),
                ("DELETE FROM provenance WHERE key = 'content_checksum'", None),
            ][op]
            con.execute(sql[0], sql[1]).fetchall()
            con.close()
            what = f"SQL: {sql[0][:60]}"
        before = p.read_bytes()

        def read():
            st = store.inspect_store(p)
            if st.kind != "ok":
                store.open_read_only(p)   # must raise a StoreError
                raise AssertionError(f"open_read_only accepted a {st.kind} store")
            info = store.store_info(p)
            checks = store.verify_checksums(p)
            return info, checks

        def oracle(res):
            info, checks = res
            if any(c["status"] in ("mismatch", "damaged", "missing") for c in checks):
                return None    # the damage was reported
            try:
                content = exo_dump(p)
            except duckdb.Error:
                content = None
            if content == reference:
                return None
            changed = "unreadable" if content is None else "content changed"
            return f"{changed} but every check passed"

        stats.add(_classify(read, "store", what, oracle, timeout_s))
        if case % write_every == 0:
            stats.add(_write_over(p, before, reference, what, timeout_s))


def _write_over(p: Path, before: bytes, reference, what: str, timeout_s: float) -> Outcome:
    """A writer over a mutated store: refused with the file unchanged, or previous rows kept."""
    from synthetic_store import synthetic_frames

    from exopareto import store
    from exopareto.store import StoreError

    trials, sims, _ = synthetic_frames(with_profiles=False)
    prev_sources = {}
    try:
        prev_sources = store.inspect_store(p).simulations
    except Exception:  # noqa: BLE001
        pass

    def write():
        with store.atomic_store(p, replacing_source="fuzz") as con:
            store.upsert_trials(con, trials)
            store.replace_source(con, "fuzz", sims, provenance={"generator": "fuzz (synthetic)"})

    try:
        _run(write, timeout_s)
    except Hang:
        return Outcome("hang", "store write", what)
    except StoreError as exc:
        if p.exists() and p.is_file() and p.read_bytes() != before:
            return Outcome("lost", "store write", what, f"refused but the file changed: {exc}")
        return Outcome("refused", "store write", what, str(exc)[:200])
    except Exception:  # noqa: BLE001
        return Outcome("traceback", "store write", what, traceback.format_exc(limit=3)[-600:])
    after = store.inspect_store(p).simulations
    lost = {s: n for s, n in prev_sources.items() if s != "fuzz" and after.get(s) != n}
    if lost:
        return Outcome("lost", "store write", what, f"sources changed: {lost} → {after}")
    return Outcome("accepted", "store write", what)


def run_all(data_dir: Path, good_store: Path, work: Path, *, n_data: int, n_opensim: int, n_store: int,
            seed: int = 0) -> Stats:
    """The three fuzz campaigns; returns the outcomes."""
    stats = Stats()
    work.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    fuzz_data_files(data_dir, work / "data", n_data, seed, stats)
    fuzz_opensim(data_dir, work / "opensim", n_opensim, seed + 1, stats)
    fuzz_stores(good_store, work / "stores", n_store, seed + 2, stats)
    stats.elapsed_s = time.perf_counter() - t0
    shutil.rmtree(work / "data", ignore_errors=True)
    return stats
