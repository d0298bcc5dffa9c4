"""Before/after check of the calculator split (issue 8): the old ``calculator.core.evaluate`` of a
git revision against ``exopareto.calculator.chain.evaluate`` on a real store, for random settings.

    python scripts/compare_calculator.py --db exopareto.duckdb --source exopareto [--rev 646d63b] [--n 150]

The old package is extracted with ``git show REV:calculator/…`` into a temporary folder and
imported as ``oldcalc``. Frames must be equal value for value (polars ``DataFrame.equals``, nulls
included) after the one documented rename (``regen_power_w_per_kg_mean`` →
``neg_power_w_per_kg_mean``, docs/calculator.md#result-columns); the paired B − A of mono:Cb vs
bi:Ec must be equal too. Prints the number of identical frames; exits 1 on the first difference.
"""

from __future__ import annotations

import argparse
import math
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
OLD_FILES = ("__init__", "browning", "core", "maf", "pareto", "phases", "power", "profiles", "settings", "stats")
DIFF_FIELDS = ("diff_mean", "diff_sd", "t", "p", "n_subjects", "mean_a", "mean_b")


def extract(rev: str, folder: Path) -> None:
    pkg = folder / "oldcalc"
    pkg.mkdir()
    for name in OLD_FILES:
        text = subprocess.run(["git", "-C", str(REPO), "show", f"{rev}:calculator/{name}.py"],
                              check=True, capture_output=True, text=True).stdout
        (pkg / f"{name}.py").write_text(text, encoding="utf-8")


def random_kwargs(rng, mono_placements) -> dict:
    fixed = rng.random() < 0.3
    return dict(condition=str(rng.choice(["noload", "loaded"])), regen_efficiency=float(rng.uniform(0, 0.6)),
                motor_peak_torque_nm=float(rng.uniform(0.5, 5)), rotor_inertia_kg_m2=float(rng.uniform(0, 1e-3)),
                motor_mass_kg=float(rng.uniform(0, 1)), placement=str(rng.choice(mono_placements)),
                transmission_ratio_hip=float(rng.uniform(5, 50)) if fixed else None,
                transmission_ratio_knee=float(rng.uniform(5, 50)) if fixed else None,
                thigh_length_m=float(rng.uniform(0.35, 0.48)), unloaded_leg_inertia_kg_m2=float(rng.uniform(1, 4)),
                browning_variant=str(rng.choice(["anchored", "verbatim"])),
                bi_waist_mass_kg=float(rng.uniform(0, 6)), mono_shank_shank_com_below_knee_m=float(rng.uniform(0, .3)))


def same(a: float, b: float) -> bool:
    return a == b or (isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--db", required=True)
    ap.add_argument("--source", default="exopareto")
    ap.add_argument("--rev", default="646d63b", help="git revision with calculator/core.py (default 646d63b)")
    ap.add_argument("--n", type=int, default=150, help="random settings (default 150)")
    args = ap.parse_args(argv)
    from exopareto.calculator import chain, compare, grid
    from exopareto.calculator.settings import MONO_PLACEMENTS, Settings

    with tempfile.TemporaryDirectory() as tmp:
        extract(args.rev, Path(tmp))
        sys.path.insert(0, tmp)
        import oldcalc.core as old
        import oldcalc.settings as old_settings

        go, gn = old.load_grid(args.db, args.source), grid.load_grid(args.db, args.source)
        rng = np.random.default_rng(7)
        for k in range(args.n):
            kw = random_kwargs(rng, MONO_PLACEMENTS)
            if kw["condition"] not in gn.conditions:
                continue
            fo = old.evaluate(go, old_settings.Settings(**kw)).rename(
                {"regen_power_w_per_kg_mean": "neg_power_w_per_kg_mean"})
            result = chain.run_model(gn, Settings(**kw))
            if fo.columns != result.frame.columns or not fo.equals(result.frame):
                print(f"DIFFERENT frame for settings {kw}")
                return 1
            for q in ("reduction_pct", "reduction_penalised_pct"):
                do = old.design_difference(go, old_settings.Settings(**kw), ("mono", "Cb"), ("bi", "Ec"), q)
                dn = compare.design_difference(result, ("mono", "Cb"), ("bi", "Ec"), q)
                if not all(same(do[f], getattr(dn, f)) for f in DIFF_FIELDS):
                    print(f"DIFFERENT B − A ({q}) for settings {kw}")
                    return 1
        print(f"{args.source}: {args.n} random settings, frames {result.frame.shape} and B − A identical "
              f"to calculator.core of {args.rev}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
