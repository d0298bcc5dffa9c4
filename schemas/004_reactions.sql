-- exopareto store, schema version 3: joint reaction forces (issue 12; solver.reactions,
-- docs/reactions.md). Reactions are the force the proximal segment exerts on the distal one through
-- the joint — hip: pelvis on femur; knee (tibiofemoral): femur on tibia; patellofemoral: femur on
-- patella — in N, expressed in the distal segment's frame: anterior_posterior (+ anterior),
-- proximal_distal (+ distal = compressive; for the patella the compression is its anterior
-- component), medial_lateral (+ lateral). One leg (the data's averaged right leg). The muscle part
-- (_muscle_n) is what the muscles' tensions contribute; total − muscle = intersegmental part
-- (gravity, segment inertia, ground reaction force). Body weight (BW) = body mass (without load)
-- × 9.81 m/s² (MyoLeg's gravity).

-- Profiles, wide: one row per simulation and gait percent, at the same gait percents as `profiles`
-- (0, 1, …, 100; row 100 repeats row 0). Forces are stored as FLOAT (4 bytes, ~7 significant
-- digits: 1e-4 N at 1 kN, far below the model's accuracy) to keep the store small; the views
-- return DOUBLE.
CREATE TABLE IF NOT EXISTS reaction_profiles (
    sim_id                                    BIGINT NOT NULL,
    gait_pct                                  DOUBLE NOT NULL,
    hip_anterior_posterior_n                   FLOAT,
    hip_anterior_posterior_muscle_n            FLOAT,
    hip_proximal_distal_n                      FLOAT,
    hip_proximal_distal_muscle_n               FLOAT,
    hip_medial_lateral_n                       FLOAT,
    hip_medial_lateral_muscle_n                FLOAT,
    knee_anterior_posterior_n                  FLOAT,
    knee_anterior_posterior_muscle_n           FLOAT,
    knee_proximal_distal_n                     FLOAT,
    knee_proximal_distal_muscle_n              FLOAT,
    knee_medial_lateral_n                      FLOAT,
    knee_medial_lateral_muscle_n               FLOAT,
    patellofemoral_anterior_posterior_n        FLOAT,
    patellofemoral_anterior_posterior_muscle_n FLOAT,
    patellofemoral_proximal_distal_n           FLOAT,
    patellofemoral_proximal_distal_muscle_n    FLOAT,
    patellofemoral_medial_lateral_n            FLOAT,
    patellofemoral_medial_lateral_muscle_n     FLOAT
    -- unique on (sim_id, gait_pct) by construction; no index (size)
);

-- Peaks: the largest magnitude over the solver's frames (all of them, not only the stored
-- profile percents) in each Perry phase (scaled to the trial's toe-off) or the whole cycle.
CREATE TABLE IF NOT EXISTS reaction_peaks (
    sim_id          BIGINT  NOT NULL,
    joint           VARCHAR NOT NULL CHECK (joint IN ('hip', 'knee', 'patellofemoral')),
    direction       VARCHAR NOT NULL CHECK (direction IN ('anterior_posterior', 'proximal_distal', 'medial_lateral')),
    phase           VARCHAR NOT NULL CHECK (phase IN ('loading_response', 'mid_stance', 'terminal_stance',
                                                      'pre_swing', 'initial_swing', 'mid_swing',
                                                      'terminal_swing', 'cycle')),
    peak_n          DOUBLE,   -- max |force| over the phase's frames, ≥ 0
    peak_signed_n   DOUBLE,   -- the force (with its sign) at that frame
    peak_gait_pct   DOUBLE,   -- where it occurs, % gait cycle
    muscle_peak_n   DOUBLE    -- max |muscle part| over the phase's frames, ≥ 0
    -- unique on (sim_id, joint, direction, phase) by construction
);

CREATE OR REPLACE VIEW v_joint_reactions AS
SELECT s.source, s.subject_id, s.trial, s.condition, s.device, s.label,
       r.gait_pct,
       split_part(r.key, '|', 1) AS joint,
       split_part(r.key, '|', 2) AS direction,
       CAST(r.force_n AS DOUBLE) AS force_n,
       r.force_n / (t.body_mass_kg * 9.81) AS force_bw,
       CAST(r.muscle_force_n AS DOUBLE) AS muscle_force_n,
       -- extra columns
       s.sim_id,
       r.muscle_force_n / (t.body_mass_kg * 9.81) AS muscle_force_bw,
       CAST(r.force_n AS DOUBLE) - r.muscle_force_n AS intersegmental_force_n,
       t.body_mass_kg * 9.81 AS body_weight_n
FROM (UNPIVOT reaction_profiles ON
        (hip_anterior_posterior_n, hip_anterior_posterior_muscle_n) AS "hip|anterior_posterior",
        (hip_proximal_distal_n, hip_proximal_distal_muscle_n) AS "hip|proximal_distal",
        (hip_medial_lateral_n, hip_medial_lateral_muscle_n) AS "hip|medial_lateral",
        (knee_anterior_posterior_n, knee_anterior_posterior_muscle_n) AS "knee|anterior_posterior",
        (knee_proximal_distal_n, knee_proximal_distal_muscle_n) AS "knee|proximal_distal",
        (knee_medial_lateral_n, knee_medial_lateral_muscle_n) AS "knee|medial_lateral",
        (patellofemoral_anterior_posterior_n, patellofemoral_anterior_posterior_muscle_n) AS "patellofemoral|anterior_posterior",
        (patellofemoral_proximal_distal_n, patellofemoral_proximal_distal_muscle_n) AS "patellofemoral|proximal_distal",
        (patellofemoral_medial_lateral_n, patellofemoral_medial_lateral_muscle_n) AS "patellofemoral|medial_lateral"
      INTO NAME key VALUE force_n, muscle_force_n) r
JOIN simulations s USING (sim_id)
LEFT JOIN trials t
       ON t.subject_id = s.subject_id AND t.trial = s.trial AND t.condition = s.condition;

-- Peaks with the % change against the same source's unassisted simulation of the same trial:
-- 100·(peak − peak_unassisted)/peak_unassisted (negative = the design reduces the peak).
CREATE OR REPLACE VIEW v_joint_reaction_peaks AS
SELECT s.source, s.subject_id, s.trial, s.condition, s.device, s.label,
       p.joint, p.direction, p.phase,
       p.peak_n,
       p.peak_n / (t.body_mass_kg * 9.81) AS peak_bw,
       CASE WHEN u.peak_n IS NULL OR u.peak_n = 0 OR p.peak_n IS NULL THEN NULL
            ELSE 100.0 * (p.peak_n - u.peak_n) / u.peak_n
       END AS change_pct_vs_unassisted,
       -- extra columns
       s.sim_id,
       p.peak_signed_n, p.peak_gait_pct, p.muscle_peak_n,
       u.peak_n AS unassisted_peak_n,
       t.body_mass_kg * 9.81 AS body_weight_n,
       s.hip_limit_nm, s.knee_limit_nm, s.status
FROM reaction_peaks p
JOIN simulations s USING (sim_id)
LEFT JOIN simulations su
       ON su.source = s.source AND su.subject_id = s.subject_id AND su.trial = s.trial
      AND su.condition = s.condition AND su.device = 'none' AND su.label = 'unassisted'
LEFT JOIN reaction_peaks u
       ON u.sim_id = su.sim_id AND u.joint = p.joint AND u.direction = p.direction AND u.phase = p.phase
LEFT JOIN trials t
       ON t.subject_id = s.subject_id AND t.trial = s.trial AND t.condition = s.condition;
