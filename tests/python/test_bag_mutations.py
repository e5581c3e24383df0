"""A fixed-seed, small run of the mutated-bag campaign (launch_scripts/bag_mutations.sh
runs the full one): damaged bags of every compression and container only ever exit 0 or
1, stay under 200 MB, and an exit 1 prints one error line."""

import bag_mutations


def test_mutated_bags_exit_cleanly(leg_dh_bin, tmp_path):
    results = bag_mutations.campaign(leg_dh_bin, 30, 7, tmp_path)
    assert set(results) == {f"{c}/{k}" for c in bag_mutations.COMPRESSIONS for k in bag_mutations.CONTAINERS}
    for variant, r in results.items():
        assert r["runs"] == 30, variant
        assert r["failures"] == [], (variant, r["failures"][:3])
        assert set(r["exit_codes"]) <= {0, 1}, (variant, r["exit_codes"])
        assert r["max_rss_kb"] < bag_mutations.RSS_LIMIT_KB, variant
        # Damage is refused, not read: most mutations must be caught.
        assert r["exit_codes"][1] >= 20, (variant, r["exit_codes"])
