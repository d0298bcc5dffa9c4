"""Time OpenSim's StaticOptimization (and CMC with --cmc) against exopareto on the same gait cycle.

Runs in one process on the shared example ../shared/datasets/opensim_gait10dof18musc (OpenSim's
Gait10dof18musc, subject01, right gait cycle 0.6183–1.8533 s; see its README):

- OpenSim SO: AnalyzeTool + StaticOptimization with the README's settings (75 frames), live.
- OpenSim CMC (``--cmc``): CMCTool with the example's RRA kinematics, tracking tasks, reserves and
  external loads over the same window (about 100 CPU-s per the README).
- exopareto: model load, AnalyzeTool-identical coordinates, geometry through the OpenSim API and the
  per-frame QP on the same 75 frames (end to end), and the QP alone given the geometry.

Prints wall and CPU seconds and the ratios. Needs the extra [opensim]. Usage::

    python benchmarks/opensim_compare.py [--data DIR] [--cmc] [--repeats 3] [--json]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def run_cmc(files, out_dir: Path, start_s: float, end_s: float) -> dict:
    """OpenSim CMC on the example with the settings of opensim-models'
    ``Pipelines/Gait10dof18musc/OutputReference/CMC/walk_Setup_CMC.xml`` (rebuilt here: model
    subject01.osim + reserves appended, RRA kinematics unfiltered, tracking tasks, external loads,
    time window 0.005 s, fast target, ipopt, equilibrium of auxiliary states), over the same cycle."""
    from exopareto.solver.opensim_model import opensim_module

    osim = opensim_module()
    root = files.root
    t0, c0 = time.perf_counter(), time.process_time()
    tool = osim.CMCTool()
    tool.setName("walk_subject")
    model = osim.Model(str(root / "model/subject01.osim"))
    reserves = osim.ForceSet(str(root / "model/gait10dof_Reserve_Actuators.xml"))
    for i in range(reserves.getSize()):
        model.updForceSet().cloneAndAppend(reserves.get(i))
    model.initSystem()
    tool.setModel(model)
    tool.setDesiredKinematicsFileName(str(root / "RRA/subject_adjusted_Kinematics_q.sto"))
    tool.setTaskSetFileName(str(root / "model/gait10dof_Kinematics_Tracking_Tasks.xml"))
    tool.setExternalLoadsFileName(str(files.grf_xml))
    tool.setLowpassCutoffFrequency(-1.0)
    tool.setInitialTime(start_s)
    tool.setFinalTime(end_s)
    tool.setTimeWindow(0.005)
    tool.setUseFastTarget(True)
    tool.setSolveForEquilibrium(True)
    tool.setMaximumNumberOfSteps(20000)
    tool.setMaxDT(1.0)
    tool.setMinDT(1e-8)
    tool.setErrorTolerance(1e-5)
    tool.setResultsDir(str(out_dir))
    tool.run()
    return {"time_s": time.perf_counter() - t0, "cpu_s": time.process_time() - c0}


def main(argv=None) -> int:
    from exopareto.solver.opensim_validation import (CYCLE_S, ExampleFiles, crosscheck,
                                                     default_example_dir)

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, help="example folder (default ../shared/datasets/opensim_gait10dof18musc)")
    ap.add_argument("--cmc", action="store_true", help="also run OpenSim CMC (about 100 CPU-s)")
    ap.add_argument("--repeats", type=int, default=3, help="exopareto repeats (fastest reported)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    data = args.data or default_example_dir()
    res = crosscheck(data, live=True, cmc=False, repeats=args.repeats)
    t = res["time_s"]
    d = res["details"]
    out = {
        "frames": d["frames"],
        "opensim_so_s": t["opensim_so"], "opensim_so_cpu_s": d["opensim_so"]["cpu_s"],
        "exopareto_end_to_end_s": t["exopareto"], "exopareto_solve_s": t["exopareto_solve"],
        "exopareto_end_to_end_cpu_s": d["exopareto_cpu_s"],
        "exopareto_split_s": d["timing_split_s"],
        "ratio_end_to_end": t["opensim_so"] / t["exopareto"],
        "ratio_solve": t["opensim_so"] / t["exopareto_solve"],
    }
    if args.cmc:
        with tempfile.TemporaryDirectory(prefix="exopareto_cmc_") as tmp:
            cmc = run_cmc(ExampleFiles.from_dir(data), Path(tmp), *CYCLE_S)
        out["opensim_cmc_s"] = cmc["time_s"]
        out["opensim_cmc_cpu_s"] = cmc["cpu_s"]
        out["ratio_cmc_end_to_end"] = cmc["time_s"] / t["exopareto"]
        out["ratio_cmc_end_to_end_cpu"] = cmc["cpu_s"] / d["exopareto_cpu_s"]
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    print(f"frames                       {out['frames']}")
    print(f"OpenSim SO                   {out['opensim_so_s']:8.3f} s wall ({out['opensim_so_cpu_s']:.3f} CPU-s)")
    if args.cmc:
        print(f"OpenSim CMC                  {out['opensim_cmc_s']:8.3f} s wall ({out['opensim_cmc_cpu_s']:.3f} CPU-s)")
    sp = out["exopareto_split_s"]
    print(f"exopareto end to end         {out['exopareto_end_to_end_s']:8.3f} s wall "
          f"({out['exopareto_end_to_end_cpu_s']:.3f} CPU-s; model+coordinates "
          f"{sp['model_and_coordinates']:.3f}, geometry {sp['geometry']:.3f}, solve {sp['solve']:.4f})")
    print(f"ratio SO / exopareto         {out['ratio_end_to_end']:8.1f}× end to end, {out['ratio_solve']:.0f}× solve alone "
          f"(wall; CPU end to end {out['opensim_so_cpu_s'] / out['exopareto_end_to_end_cpu_s']:.1f}×)")
    if args.cmc:
        print(f"ratio CMC / exopareto        {out['ratio_cmc_end_to_end']:8.0f}× end to end (wall), "
              f"{out['ratio_cmc_end_to_end_cpu']:.0f}× (CPU)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
