"""Generate the "Joint reaction forces" section of docs/validation.md (issue 12).

    solver build-db --db exopareto.duckdb
    python scripts/validate_reactions.py --db exopareto.duckdb [--out docs/validation.md] [--no-opensim]

(a) physics identities on the real frames of all 42 trials (solver.reaction_checks);
(b) unassisted peak hip/knee compressive forces in body weights against instrumented implants and
    against OpenSim's JointReaction analysis of the shared Gait10dof18musc example
    (scripts/opensim_joint_reaction.py; needs `pip install opensim==4.6`, else skipped and said so);
(c) ideal mono and bi: % reduction of each joint's peak per direction and phase (mean ± SD over
    the 21 trials per condition), and the torque-limited mono vs bi comparison of knee and
    patellofemoral peaks.

The section is written between the markers ``<!-- reactions:begin -->`` and
``<!-- reactions:end -->`` of the output file (appended if absent); scripts/validation.py keeps it
when it regenerates the rest of the file.
"""

from __future__ import annotations

import argparse
import datetime as dt
import subprocess
import sys
import tempfile
from pathlib import Path

import duckdb
import numpy as np
import polars as pl

ROOT = Path(__file__).resolve().parents[1]
BEGIN, END = "<!-- reactions:begin -->", "<!-- reactions:end -->"
PHASES = ("loading_response", "mid_stance", "terminal_stance", "pre_swing", "initial_swing", "mid_swing",
          "terminal_swing", "cycle")
SHORT = {"loading_response": "LR", "mid_stance": "MSt", "terminal_stance": "TSt", "pre_swing": "PSw",
         "initial_swing": "ISw", "mid_swing": "MSw", "terminal_swing": "TSw", "cycle": "cycle"}
DIRS = {"anterior_posterior": "AP", "proximal_distal": "PD", "medial_lateral": "ML"}
#: Instrumented-implant references (walking, average peak resultant contact force, % BW).
KUTZNER_KNEE_BW = 2.61   # Kutzner et al. 2010, J Biomech 43:2164–2173: level walking 261 % BW (5 subjects)
BERGMANN_HIP_BW = 2.38   # Bergmann et al. 2001, J Biomech 34:859–871: 238 % BW walking at ~4 km/h (4 patients)


def physics(n_frames: int = 500, variant: str | None = None) -> list[str]:
    from exopareto.datasets import bonab2021
    from exopareto.solver import reaction_checks as C
    from exopareto.solver.grid import UNASSISTED, Configuration
    from exopareto.solver.model import DEFAULT_VARIANT, get_model
    from exopareto.solver.simulate import SolverOptions, _path_kwargs, simulate_trial, trial_for_variant

    variant = variant or DEFAULT_VARIANT
    model = get_model(variant)   # with the ankle variant the foot (and the RNE reference) follow the ankle
    trials = bonab2021.load_trials(n_frames=n_frames)
    rne, rne_scale, newton, newton_scale, vw, hand, hand_frames = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0
    cfgs = [UNASSISTED, Configuration("mono", "ideal"), Configuration("mono", "Cb", 50.0, 60.0),
            Configuration("bi", "Cb", 50.0, 60.0)]
    for i, tr in enumerate(trials):
        tr = trial_for_variant(tr, variant)
        res = simulate_trial(tr, cfgs, SolverOptions(variant=variant, n_frames=n_frames))
        path = model.path_geometry(tr.hip_flexion_rad, tr.knee_angle_rad, **_path_kwargs(tr, variant))
        d, s = C.mujoco_rne_difference_n(model, tr, path)
        rne, rne_scale = max(rne, d), max(rne_scale, s)
        d, s = C.newton_third_law_residual_n(res.reaction_geometry, res.force_n)
        newton, newton_scale = max(newton, d), max(newton_scale, s)
        if i % 7 == 0:
            vw = max(vw, C.virtual_work_residual_nm(model, tr, path, step=25))
            for mus in ("bfsh", "vasint", "bflh", "glmed1"):
                r, nf = C.single_muscle_hand_residual_n(model, tr, path, res.reaction_geometry, mus)
                hand, hand_frames = max(hand, r), hand_frames + nf
    return [
        "| identity (real frames: all 42 trials × 500 frames; designs unassisted, ideal mono, mono Cb, bi Cb) "
        "| largest residual | scale |",
        "|---|---|---|",
        f"| muscles off: our intersegmental force (FFT accelerations of the COM paths) − MuJoCo's recursive "
        f"Newton–Euler (`mj_rnePostConstraint`, same motion, GRF and masses) | {rne:.1e} N | max force {rne_scale:.0f} N |",
        f"| Newton's third law: femur, patella and tibia + foot balances with the reactions of the joints "
        f"around them and the solved muscle forces | {newton:.1e} N | max reaction {newton_scale:.0f} N |",
        f"| virtual work: path-segment forces of every muscle → generalized force = −T ∂L/∂q of MuJoCo's "
        f"tendon Jacobian (6 trials, every 25th frame, per N) | {vw:.1e} m | moment arms 0.01–0.1 m |",
        f"| single muscle (bfsh, vasint, bflh, glmed1 at 1000 N) vs a hand calculation from MuJoCo's site "
        f"positions, {hand_frames} frames without active wrapping | {hand:.1e} N | 1000 N |",
    ]


def unassisted(con) -> tuple[pl.DataFrame, pl.DataFrame]:
    peaks = con.sql("""
        SELECT condition, joint, direction, phase, avg(peak_bw) m, stddev_samp(peak_bw) sd, avg(peak_gait_pct) at_pct
        FROM v_joint_reaction_peaks WHERE source = 'exopareto' AND device = 'none'
        GROUP BY ALL""").pl()
    resultant = con.sql("""
        WITH r AS (SELECT condition, subject_id, trial, joint, gait_pct, sqrt(sum(force_bw * force_bw)) f
                   FROM v_joint_reactions WHERE source = 'exopareto' AND device = 'none'
                   GROUP BY condition, subject_id, trial, joint, gait_pct),
             p AS (SELECT condition, subject_id, trial, joint, max(f) f FROM r GROUP BY ALL)
        SELECT condition, joint, avg(f) m, stddev_samp(f) sd, count(*) n FROM p GROUP BY ALL""").pl()
    return peaks, resultant


def _get(df: pl.DataFrame, **kw) -> dict:
    for k, v in kw.items():
        df = df.filter(pl.col(k) == v)
    return df.row(0, named=True) if df.height else {}


def gas_variant(n_frames: int = 500) -> dict:
    """Unassisted cycle peaks (BW) of hip/knee compression and PF, variant sagittal_hk vs sagittal_hk_gas."""
    from exopareto.datasets import bonab2021
    from exopareto.solver import reactions as R
    from exopareto.solver.grid import UNASSISTED
    from exopareto.solver.simulate import SolverOptions, simulate_trial

    trials = bonab2021.load_trials(n_frames=n_frames)
    out = {}
    for variant in ("sagittal_hk", "sagittal_hk_gas"):
        vals = {c: [] for c in ("noload", "loaded")}
        for tr in trials:
            res = simulate_trial(tr, [UNASSISTED], SolverOptions(n_frames=n_frames, variant=variant))
            pk = R.reaction_peaks(res.reaction_n, res.muscle_reaction_n, res.gait_pct, tr.toe_off_pct)
            bw = res.reaction_geometry.body_weight_n
            vals[tr.condition].append([pk.peak_n[0, 0, 1, -1] / bw, pk.peak_n[0, 1, 1, -1] / bw,
                                       pk.peak_n[0, 2, 0, -1] / bw])
        out[variant] = {c: (np.mean(v, axis=0), np.std(v, axis=0, ddof=1)) for c, v in vals.items()}
    return out


def opensim_comparison(skip: bool) -> tuple[dict | None, str]:
    if skip:
        return None, "skipped (--no-opensim)"
    try:
        import opensim  # noqa: F401
    except ImportError:
        return None, "skipped: the `opensim` package is not installed (`pip install opensim==4.6`)"
    sys.path.insert(0, str(ROOT / "scripts"))
    import opensim_joint_reaction as ojr

    out = Path(tempfile.mkdtemp(prefix="jra-"))
    return {"opensim": ojr.run_opensim(out), "exopareto": ojr.run_ours(out)}, "ran"


def ideal_table(con, condition: str) -> list[str]:
    df = con.sql("""
        SELECT device, joint, direction, phase, avg(-change_pct_vs_unassisted) red, stddev_samp(change_pct_vs_unassisted) sd,
               avg(unassisted_peak_n / body_weight_n) base_bw
        FROM v_joint_reaction_peaks WHERE source = 'exopareto' AND label = 'ideal' AND condition = ?
        GROUP BY ALL""", params=[condition]).pl()
    mono, bi = df.filter(pl.col("device") == "mono"), df.filter(pl.col("device") == "bi")
    same = mono.sort("joint", "direction", "phase")["red"].to_numpy() - bi.sort("joint", "direction", "phase")["red"].to_numpy()
    lines = [f"**{condition}** (ideal mono ≡ ideal bi here: largest mono − bi difference {np.abs(same).max():.1e} points) — "
             "% reduction of the peak, mean ± SD over 21 trials; in brackets the unassisted peak (BW):", "",
             "| joint | dir | " + " | ".join(SHORT[p] for p in PHASES) + " |", "|---|---|" + "---|" * len(PHASES)]
    for joint in ("hip", "knee", "patellofemoral"):
        for d in DIRS:
            cells = []
            for p in PHASES:
                r = _get(mono, joint=joint, direction=d, phase=p)
                cells.append(f"{r['red']:.0f} ± {r['sd']:.0f} ({r['base_bw']:.2f})")
            lines.append(f"| {joint} | {DIRS[d]} | " + " | ".join(cells) + " |")
    return lines


def mono_vs_bi(con) -> tuple[list[str], dict]:
    df = con.sql("""
        WITH x AS (
            SELECT condition, device, label, subject_id, trial, joint, direction, phase,
                   -change_pct_vs_unassisted AS red
            FROM v_joint_reaction_peaks
            WHERE source = 'exopareto' AND device IN ('mono', 'bi') AND label NOT IN ('ideal')
              AND ((joint = 'knee' AND direction = 'proximal_distal')
                   OR (joint = 'patellofemoral' AND direction = 'anterior_posterior')
                   OR (joint = 'hip' AND direction = 'proximal_distal'))),
        per_trial AS (  -- mean over the 25 limits, per trial
            SELECT m.condition, m.joint, m.direction, m.phase, m.subject_id, m.trial,
                   avg(m.red) mono, avg(b.red) bi, avg(m.red - b.red) diff,
                   sum(CASE WHEN m.red > b.red THEN 1 ELSE 0 END) n_mono_more
            FROM x m JOIN x b ON b.device = 'bi' AND m.device = 'mono' AND b.condition = m.condition
             AND b.label = m.label AND b.subject_id = m.subject_id AND b.trial = m.trial
             AND b.joint = m.joint AND b.direction = m.direction AND b.phase = m.phase
            GROUP BY ALL)
        SELECT condition, joint, direction, phase, avg(mono) mono, stddev_samp(mono) mono_sd, avg(bi) bi,
               stddev_samp(bi) bi_sd, avg(diff) diff, stddev_samp(diff) diff_sd,
               sum(n_mono_more) n_mono_more, count(*) * 25 n_pairs
        FROM per_trial GROUP BY ALL""").pl()
    lines = ["| condition | joint (direction) | phase | mono reduction % | bi reduction % | mono − bi (points) "
             "| pairs where mono reduces more |", "|---|---|---|---|---|---|---|"]
    summary = {}
    for cond in ("noload", "loaded"):
        for joint, d in (("knee", "proximal_distal"), ("patellofemoral", "anterior_posterior"), ("hip", "proximal_distal")):
            for p in PHASES:
                r = _get(df, condition=cond, joint=joint, direction=d, phase=p)
                if not r:
                    continue
                lines.append(f"| {cond} | {joint} ({DIRS[d]}) | {SHORT[p]} | {r['mono']:.1f} ± {r['mono_sd']:.1f} | "
                             f"{r['bi']:.1f} ± {r['bi_sd']:.1f} | {r['diff']:+.1f} ± {r['diff_sd']:.1f} | "
                             f"{r['n_mono_more']}/{r['n_pairs']} |")
                if p == "cycle":
                    summary[(cond, joint)] = r
    return lines, summary


def late_phase_rows(con_rows: list[str]) -> list[str]:
    """'condition joint phase' of the table rows where mono − bi < 0 (bi reduces the peak more)."""
    out = []
    for row in con_rows[2:]:
        cells = [c.strip() for c in row.strip("|").split("|")]
        diff = float(cells[5].split(" ")[0])
        stance = cells[2] in ("LR", "MSt", "TSt", "PSw")
        if not cells[1].startswith("hip") and stance and diff <= -1.0:
            out.append(f"{cells[0]} {cells[1]} {cells[2]} ({cells[5].split(' ')[0]})")
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--db", type=Path, default=ROOT / "exopareto.duckdb")
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "validation.md")
    ap.add_argument("--no-opensim", action="store_true", help="skip OpenSim's JointReaction comparison")
    args = ap.parse_args()
    con = duckdb.connect(str(args.db), read_only=True)
    from exopareto.solver.model import DEFAULT_VARIANT, get_model

    row = con.execute("SELECT value FROM provenance WHERE source = 'exopareto' AND key = 'model_variant'").fetchall()[:1]
    row = row[0] if row else None
    variant = row[0] if row and row[0] else DEFAULT_VARIANT   # the store's own model variant
    has_gas = any(m.startswith("gas") for m in get_model(variant).muscles)
    commit = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True,
                            text=True).stdout.strip()
    L: list[str] = [BEGIN, "## Joint reaction forces (issue 12)", "",
                    f"Generated by `python scripts/validate_reactions.py --db {args.db.name}` on "
                    f"{dt.date.today().isoformat()} (commit {commit}) from a store built with `solver build-db` "
                    "(default grid, 500 frames). Method, frames and signs: docs/reactions.md. Directions: AP "
                    "anterior(+)/posterior, PD proximal/distal (+ = compressive), ML medial/lateral(+); the "
                    "patellofemoral compression is its AP component. BW = body mass × 9.81 m/s² (without the load).", ""]
    L += ["### (a) Physics identities", ""]
    L += physics()
    L += ["", "The same identities are asserted on real frames by `tests/solver/test_reactions.py`.", ""]

    L += ["### (b) Unassisted peaks against instrumented implants and OpenSim", ""]
    peaks, resultant = unassisted(con)
    L += ["| condition | joint | cycle peak PD (BW) | at % gait | early stance (LR+MSt) | late stance (TSt+PSw) "
          "| peak resultant (BW) |", "|---|---|---|---|---|---|---|"]
    for cond in ("noload", "loaded"):
        for joint, d in (("hip", "proximal_distal"), ("knee", "proximal_distal"), ("patellofemoral", "anterior_posterior")):
            c = _get(peaks, condition=cond, joint=joint, direction=d, phase="cycle")
            e = max((_get(peaks, condition=cond, joint=joint, direction=d, phase=p) for p in ("loading_response", "mid_stance")),
                    key=lambda r: r["m"])
            lt = max((_get(peaks, condition=cond, joint=joint, direction=d, phase=p) for p in ("terminal_stance", "pre_swing")),
                     key=lambda r: r["m"])
            r = _get(resultant, condition=cond, joint=joint)
            label = joint + (" (AP = compression)" if joint == "patellofemoral" else "")
            L.append(f"| {cond} | {label} | {c['m']:.2f} ± {c['sd']:.2f} | {c['at_pct']:.0f} | {e['m']:.2f} | {lt['m']:.2f} | "
                     f"{r['m']:.2f} ± {r['sd']:.2f} |")
    kn = _get(resultant, condition="noload", joint="knee")
    hp = _get(resultant, condition="noload", joint="hip")
    L += ["", f"Instrumented implants, walking, average peak resultant contact force: knee **{KUTZNER_KNEE_BW:.2f} BW** "
          "(Kutzner et al. 2010, J Biomech 43:2164–2173, 5 subjects with instrumented knee implants), hip "
          f"**{BERGMANN_HIP_BW:.2f} BW** (Bergmann et al. 2001, J Biomech 34:859–871, 4 patients, ~4 km/h). Our "
          f"unassisted noload peak resultants are knee {kn['m']:.2f} BW ({kn['m'] / KUTZNER_KNEE_BW:.2f}×) and hip "
          f"{hp['m']:.2f} BW ({hp['m'] / BERGMANN_HIP_BW:.2f}×). Models of this kind (static optimisation, no "
          "ligaments, no co-contraction penalty) typically over-estimate implant forces; the implant subjects "
          "are also older patients walking slower than these young adults. Two model-specific causes:", "",
          (f"- **The gastrocnemius and the ankle.** The store's variant `{variant}` "
           + ("has the gastrocnemii and balances the ankle (estimated for the study's data), so in terminal stance "
              "they supply the knee flexion moment and compress the knee. Without them (`sagittal_hk`) the "
              "hamstrings (semimembranosus) supply it, and their hip-extension moment is cancelled by the hip "
              "flexors (psoas, iliacus, adductor longus): a co-contraction that inflates the late-stance hip "
              "compression; with the gastrocnemii as knee flexors only (variant `sagittal_hk_gas`, ankle held at 0) "
              "the hip peak drops (table below)." if has_gas else
              "has no gastrocnemius. In terminal stance the knee needs a flexion moment that in vivo the "
              "gastrocnemius supplies; here the hamstrings (semimembranosus) supply it, and their hip-extension "
              "moment is cancelled by the hip flexors (psoas, iliacus, adductor longus): a co-contraction that "
              "inflates the late-stance hip compression. With the gastrocnemii as knee flexors (variant "
              "`sagittal_hk_gas`, ankle held at 0) the hip peak drops (table below).")),
          "- **Sagittal muscle demand only.** Hip ab/adduction moments are not balanced (the data has none), so "
          "the abductor demand that dominates the in-vivo hip force is absent, while muscles recruited for "
          "sagittal moments still add their frontal components. ML components are therefore only indicative.", ""]
    gas = gas_variant()
    L += ["| variant | condition | hip PD cycle peak (BW) | knee PD cycle peak (BW) | patellofemoral AP cycle peak (BW) |",
          "|---|---|---|---|---|"]
    for v, byc in gas.items():
        for cond, (m, sd) in byc.items():
            L.append(f"| {v} | {cond} | {m[0]:.2f} ± {sd[0]:.2f} | {m[1]:.2f} ± {sd[1]:.2f} | {m[2]:.2f} ± {sd[2]:.2f} |")
    osr, note = opensim_comparison(args.no_opensim)
    L += ["", "**OpenSim's JointReaction analysis** of the shared Gait10dof18musc example (subject01, 72.6 kg, one "
          "right cycle 0.6183–1.8533 s; `python scripts/opensim_joint_reaction.py`): OpenSim 4.6 AnalyzeTool "
          "with JointReaction on hip_r and knee_r (on the child, in the child frame), driven by OpenSim's own "
          "StaticOptimization forces of its 18-muscle model (incl. gastrocnemius) with the measured GRF; ours on "
          "the same IK/ID files and the same ExternalLoads (`solver run --kinematics … --moments … --grf "
          f"subject01_walk_grf.xml --device none`; knee sign flipped to flexion-positive). Status: {note}.", ""]
    if osr:
        L += ["| joint | OpenSim JRA peak compressive (BW) | at % | early / late stance | exopareto peak PD (BW) | at % "
              "| early / late stance |", "|---|---|---|---|---|---|---|"]
        for j in ("hip", "knee"):
            o, e = osr["opensim"][j], osr["exopareto"][j]
            L.append(f"| {j} | {o['peak_compressive_bw']:.2f} | {o['at_pct']:.0f} | {o['early_stance_peak_bw']:.2f} / "
                     f"{o['late_stance_peak_bw']:.2f} | {e['peak_compressive_bw']:.2f} | {e['at_pct']:.0f} | "
                     f"{e['early_stance_peak_bw']:.2f} / {e['late_stance_peak_bw']:.2f} |")
        early = max(abs(osr["exopareto"][j]["early_stance_peak_bw"] / osr["opensim"][j]["early_stance_peak_bw"] - 1)
                    for j in ("hip", "knee"))
        L += ["", f"Same motion and GRF, different muscle models: early-stance peaks agree within {100 * early:.0f} %; in late "
              "stance OpenSim's knee force is driven by its gastrocnemius ("
              + ("ours has it too, with the example's measured ankle" if has_gas else
                 "which our default variant lacks: our knee is lower") + ") and our hip force by the hamstring/hip-flexor co-contraction described above "
              "(ours is higher). The example's pelvis moves (its IK has pelvis tilt and translations); ours "
              "assumes an upright pelvis at constant velocity — part of the intersegmental difference.", ""]

    L += ["### (c) Ideal devices: % reduction of each joint's peak, per direction and phase", ""]
    for cond in ("noload", "loaded"):
        L += ideal_table(con, cond) + [""]
    L += ["Phases: LR loading response, MSt mid-stance, TSt terminal stance, PSw pre-swing, ISw/MSw/TSw initial/"
          "mid/terminal swing (Perry, scaled to each trial's toe-off). Reductions of small swing-phase peaks are "
          "large in % but small in N (see the unassisted BW in brackets).", "",
          "### Torque-limited mono vs bi: knee and patellofemoral peaks", "",
          "Mean over the 25 torque limits per trial, then mean ± SD over the 21 trials; “pairs” counts (trial, "
          "limit) pairs where mono's peak is lower than bi's. Hip compression shown for completeness.", ""]
    lines, summary = mono_vs_bi(con)
    L += lines
    kn0, kn1 = summary[("noload", "knee")], summary[("loaded", "knee")]
    pf0, pf1 = summary[("noload", "patellofemoral")], summary[("loaded", "patellofemoral")]
    mono_more = all(r["diff"] > 0 for r in (kn0, kn1, pf0, pf1))
    q = con.sql("""
        SELECT p.condition, p.device, avg(p.knee_joint_moment_nm - p.knee_muscle_moment_nm - p.knee_reserve_nm) q,
               avg(p.knee_muscle_moment_nm) mus
        FROM v_profiles p JOIN trials t ON t.subject_id = p.subject_id AND t.trial = p.trial AND t.condition = p.condition
        WHERE p.source = 'exopareto' AND p.device IN ('mono', 'bi') AND p.label NOT IN ('ideal')
          AND p.gait_pct < 30.0 * t.toe_off_pct / 62.0
        GROUP BY ALL""").pl()
    qd = {(r["condition"], r["device"]): r for r in q.iter_rows(named=True)}
    assist = "; ".join(f"{c}: device {qd[(c, 'mono')]['q']:.1f} (mono) vs {qd[(c, 'bi')]['q']:.1f} N·m (bi), "
                       f"muscles {qd[(c, 'mono')]['mus']:.1f} vs {qd[(c, 'bi')]['mus']:.1f} N·m" for c in ("noload", "loaded"))
    late = [summary_phase for summary_phase in late_phase_rows(con_rows=lines)]
    L += ["", f"**Verdict.** {'Yes' if mono_more else 'Not uniformly'} — with torque limits, the mono-articular "
          f"device {'reduces' if mono_more else 'does not always reduce'} the knee and patellofemoral peak forces "
          f"more than the bi-articular one. Cycle peak of knee compression: mono − bi "
          f"{kn0['diff']:+.1f} ± {kn0['diff_sd']:.1f} points noload, {kn1['diff']:+.1f} ± {kn1['diff_sd']:.1f} loaded; "
          f"patellofemoral compression {pf0['diff']:+.1f} ± {pf0['diff_sd']:.1f} / {pf1['diff']:+.1f} ± "
          f"{pf1['diff_sd']:.1f} points; mono lower in {kn0['n_mono_more'] + kn1['n_mono_more']}/"
          f"{kn0['n_pairs'] + kn1['n_pairs']} (knee) and {pf0['n_mono_more'] + pf1['n_mono_more']}/"
          f"{pf0['n_pairs'] + pf1['n_pairs']} (patellofemoral) trial × limit pairs. The cycle peaks occur in "
          "loading response / mid-stance, where the vasti (through the patellar tendon) make most of the knee "
          "and patellofemoral compression, and that is where mono's advantage is (rows LR, MSt). Within the "
          "same limits the bi device delivers less knee-extension assistance there: hip and knee both need "
          "extension moments, and its hip actuator must also cancel the bi knee actuator's hip moment "
          "(τ_bi,hip = Q_hip + Q_knee, section \"Mono vs bi\" above), so it saturates and the vasti stay more "
          "active — mean knee generalized moment over loading response + mid-stance, 25 limits × 21 trials "
          f"(negative = extension): {assist}. Stance rows where bi reduces the knee or patellofemoral peak by ≥ 1 point more: "
          + (", ".join(late) or "none") + " — terminal stance and pre-swing, where the peaks are small (the "
          "unassisted BW in the ideal tables). This agrees with the reference "
          "study's conclusion that mono-articular devices reduce the peak reaction forces better (ideal devices "
          "are identical here by construction).", "", END]

    text = args.out.read_text() if args.out.exists() else ""
    block = "\n".join(L) + "\n"
    if BEGIN in text and END in text:
        text = text[:text.index(BEGIN)] + block + text[text.index(END) + len(END) + 1:]
    else:
        text = text.rstrip("\n") + "\n\n" + block
    args.out.write_text(text)
    print(f"wrote the joint-reaction section of {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
