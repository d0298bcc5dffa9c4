"""The synthetic store (tests/synthetic_store.py) is what the app tests assume.

SYNTHETIC DATA: the store checked here is made up by tests/synthetic_store.py.
"""

from __future__ import annotations

import duckdb

from exopareto import store
from synthetic_store import LABELS


def test_synthetic_store_has_the_views_the_app_reads(synthetic_db):
    con = duckdb.connect(str(synthetic_db), read_only=True)
    try:
        n = con.execute("SELECT count(*) FROM v_config_summary WHERE source='exopareto'").fetchone()[0]
        # 2 conditions × (unassisted + 2 devices × (ideal + 5 labels))
        assert n == 2 * (1 + 2 * (1 + len(LABELS)))
        red = dict(con.execute(
            "SELECT label, metabolic_reduction_pct_mean FROM v_config_summary "
            "WHERE source='exopareto' AND condition='noload' AND device='mono'").fetchall())
        # more torque → larger saving; the ideal device saves the most
        assert red["ideal"] > red["Aa"] > red["Cc"] > red["Ee"] > 0
        n_prof = con.execute("SELECT count(*) FROM v_profiles WHERE source='reference'").fetchone()[0]
        assert n_prof == 0
    finally:
        con.close()
    assert store.read_schema_version(synthetic_db) == store.SCHEMA_VERSION
