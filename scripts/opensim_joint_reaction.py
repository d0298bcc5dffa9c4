"""OpenSim's JointReaction analysis of the shared Gait10dof18musc example, and our solver on the
same motion, for docs/validation.md ("Joint reaction forces", part b).

    pip install opensim==4.6        # optional, only for this script (Python 3.11)
    python scripts/opensim_joint_reaction.py [--out /tmp/jra] [--json]

OpenSim side: AnalyzeTool on ``model/subject01.osim`` with the example's reserve actuators, the IK
coordinates low-pass filtered at 6 Hz, the measured GRF (``subject01_walk_grf.xml``), time
0.6183–1.8533 s (one right gait cycle), and a JointReaction analysis of ``hip_r`` and ``knee_r``
(force on the child, in the child frame) driven by OpenSim's own StaticOptimization muscle forces
(``results/opensim_so/so_StaticOptimization_force.sto``, made with the same settings; see the
dataset README).

Our side: ``solver run`` on the same IK/ID files and the same ExternalLoads (``--grf``), unassisted.
The example's knee angle is negative in flexion (gait2392 convention), ours positive: the script
writes sign-flipped copies of the knee angle and moment into the output folder first.

Prints the peak compressive (−y in the child frame for OpenSim) hip and knee forces in BW for both,
and their timing in % of the gait cycle.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared/datasets/opensim_gait10dof18musc"
T0, T1, TOE_OFF = 0.6183, 1.8533, 1.41
MASS_KG = 72.6
G = 9.81


def _stance_halves(pct: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Frames of loading response + mid-stance, and of terminal stance + pre-swing (Perry phases
    scaled to this cycle's toe-off)."""
    from exopareto.datasets.phases import phase_index

    ph = phase_index(pct, TOE_OFF_PCT)
    return (ph <= 1), (ph == 2) | (ph == 3)


TOE_OFF_PCT = 100 * (TOE_OFF - T0) / (T1 - T0)


def run_opensim(out: Path) -> dict:
    import opensim as osim

    setup = out / "jra_setup.xml"
    setup.write_text(f"""<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="40000">
  <AnalyzeTool name="jra">
    <model_file>{DATA / "model/subject01.osim"}</model_file>
    <replace_force_set>false</replace_force_set>
    <force_set_files>{DATA / "model/gait10dof_Reserve_Actuators.xml"}</force_set_files>
    <results_directory>{out}</results_directory>
    <initial_time>{T0}</initial_time>
    <final_time>{T1}</final_time>
    <AnalysisSet name="Analyses">
      <objects>
        <JointReaction name="JR">
          <on>true</on>
          <start_time>{T0}</start_time>
          <end_time>{T1}</end_time>
          <step_interval>1</step_interval>
          <in_degrees>true</in_degrees>
          <forces_file>{DATA / "results/opensim_so/so_StaticOptimization_force.sto"}</forces_file>
          <joint_names>hip_r knee_r</joint_names>
          <apply_on_bodies>child</apply_on_bodies>
          <express_in_frame>child</express_in_frame>
        </JointReaction>
      </objects>
    </AnalysisSet>
    <external_loads_file>{DATA / "ExperimentalData/subject01_walk_grf.xml"}</external_loads_file>
    <coordinates_file>{DATA / "IK/subject01_walk_IK.mot"}</coordinates_file>
    <lowpass_cutoff_frequency_for_coordinates>6</lowpass_cutoff_frequency_for_coordinates>
  </AnalyzeTool>
</OpenSimDocument>
""")
    tool = osim.AnalyzeTool(str(setup))
    if not tool.run():
        raise RuntimeError("OpenSim AnalyzeTool failed")
    sto = out / "jra_JR_ReactionLoads.sto"
    from exopareto.datasets.opensim import read_storage

    st = read_storage(sto)
    t = st.time
    pct = 100 * (t - T0) / (T1 - T0)
    res = {}
    for joint, body in (("hip", "femur_r"), ("knee", "tibia_r")):
        fy = st.column(f"{joint}_r_on_{body}_in_{body}_fy")
        comp = -fy                                         # distal-directed on the child = compressive
        fx = st.column(f"{joint}_r_on_{body}_in_{body}_fx")
        k = int(np.argmax(comp))
        early, late = _stance_halves(pct)
        res[joint] = {"peak_compressive_bw": float(comp[k] / (MASS_KG * G)), "at_pct": float(pct[k]),
                      "early_stance_peak_bw": float(comp[early].max() / (MASS_KG * G)),
                      "late_stance_peak_bw": float(comp[late].max() / (MASS_KG * G)),
                      "peak_ap_bw": float(np.abs(fx).max() / (MASS_KG * G)),
                      "peak_resultant_bw": float(np.sqrt(fx ** 2 + fy ** 2).max() / (MASS_KG * G))}
    res["file"] = str(sto)
    return res


def run_ours(out: Path) -> dict:
    from exopareto.datasets.opensim import read_storage, write_storage

    ik, idf = read_storage(DATA / "IK/subject01_walk_IK.mot"), read_storage(DATA / "ID/subject01_walk_ID.sto")
    ik_cols = {lb: ik.column(lb) * (-1 if lb == "knee_angle_r" else 1) for lb in ("hip_flexion_r", "knee_angle_r")}
    id_cols = {lb: idf.column(lb) * (-1 if lb == "knee_angle_r_moment" else 1)
               for lb in ("hip_flexion_r_moment", "knee_angle_r_moment")}
    ikf = write_storage(out / "ik_knee_flexion_positive.mot", ik.time, ik_cols, in_degrees=True)
    idff = write_storage(out / "id_knee_flexion_positive.sto", idf.time, id_cols, in_degrees=False)
    cmd = [sys.executable, "-m", "exopareto.cli", "run", "--kinematics", str(ikf), "--moments", str(idff),
           "--start-s", str(T0), "--end-s", str(T1), "--toe-off-s", str(TOE_OFF), "--mass-kg", str(MASS_KG),
           "--device", "none", "--grf", str(DATA / "ExperimentalData/subject01_walk_grf.xml"), "--json"]
    run = subprocess.run(cmd, capture_output=True, text=True, check=True)
    allp = json.loads(run.stdout)["joint_reaction_peaks"]
    peaks = allp["cycle"]

    def phase_max(j, phases):
        return max(allp[p][j]["proximal_distal"]["peak_bw"] for p in phases)

    return {j: {"peak_compressive_bw": peaks[j]["proximal_distal"]["peak_bw"],
                "at_pct": peaks[j]["proximal_distal"]["peak_gait_pct"],
                "early_stance_peak_bw": phase_max(j, ("loading_response", "mid_stance")),
                "late_stance_peak_bw": phase_max(j, ("terminal_stance", "pre_swing")),
                "peak_ap_bw": peaks[j]["anterior_posterior"]["peak_bw"]} for j in ("hip", "knee")}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    out = args.out or Path(tempfile.mkdtemp(prefix="jra-"))
    out.mkdir(parents=True, exist_ok=True)
    result = {"opensim": run_opensim(out), "exopareto": run_ours(out)}
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        for j in ("hip", "knee"):
            o, e = result["opensim"][j], result["exopareto"][j]
            print(f"{j:5s} peak compressive: OpenSim JRA {o['peak_compressive_bw']:.2f} BW at {o['at_pct']:.0f} % "
                  f"(early/late stance {o['early_stance_peak_bw']:.2f}/{o['late_stance_peak_bw']:.2f}) | exopareto "
                  f"{e['peak_compressive_bw']:.2f} BW at {e['at_pct']:.0f} % "
                  f"(early/late stance {e['early_stance_peak_bw']:.2f}/{e['late_stance_peak_bw']:.2f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
