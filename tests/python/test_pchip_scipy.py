"""The knee coupling curves (`leg_dh coupling`) against SciPy's PchipInterpolator.

docs/model.md §9: each curve is a PCHIP with SciPy's slopes (weighted harmonic mean
inside, the three-point shape-preserving rule at the ends), held flat outside the knots.
SciPy builds the same curve with its own code; inside the knot range the two must agree
to rounding, outside leg_dh must give the end knot values.
"""

import csv
import subprocess

import numpy as np
from scipy.interpolate import PchipInterpolator

TOL = 1e-12

# Five unevenly spaced knots and three non-monotone curves chosen so that every branch
# of the slope rules is taken: interior slopes of equal-sign and of opposite-sign
# secants (0), a flat segment (zero secant), and at the ends the plain three-point
# slope, the slope set to 0 (its sign differs from the first secant's) and the slope
# limited to 3x the first secant (the secants change sign).
FLEXION = [-0.2, 0.1, 0.9, 1.15, 2.3]
CURVES = {
    "knee_sliding": [0.0, 0.004, 0.0145, 0.012, 0.021],
    "knee_medial": [0.0, 0.0003, -0.0157, -0.01, 0.002],
    "knee_gap": [0.0, 0.0003, 0.0083, 0.0083, -0.005],
}
KNOTS_KEY = {"knee_sliding": "sliding_knots", "knee_medial": "medial_knots", "knee_gap": "gap_knots"}


def end_slope_case(h0, h1, d0, d1):
    """Which end rule SciPy's `_edge_case` applies (to check the knots reach them all)."""
    m = ((2 * h0 + h1) * d0 - h0 * d1) / (h0 + h1)
    if np.sign(m) != np.sign(d0):
        return "zero"
    if np.sign(d0) != np.sign(d1) and abs(m) > 3 * abs(d0):
        return "limited"
    return "three-point"


def test_knots_reach_every_end_rule():
    x = np.array(FLEXION)
    h = np.diff(x)
    cases = set()
    for y in CURVES.values():
        d = np.diff(y) / h
        cases.add(end_slope_case(h[0], h[1], d[0], d[1]))
        cases.add(end_slope_case(h[-1], h[-2], d[-1], d[-2]))
    assert cases == {"zero", "limited", "three-point"}


def write_config(path):
    lines = ["leg_dh:", "  ros__parameters:", "    coupling:"]
    lines.append(f"      flexion_knots: [{', '.join(repr(v) for v in FLEXION)}]")
    for name, values in CURVES.items():
        lines.append(f"      {KNOTS_KEY[name]}: [{', '.join(repr(v) for v in values)}]")
    path.write_text("\n".join(lines) + "\n")


def test_coupling_curves_match_scipy_pchip(leg_dh_bin, tmp_path):
    cfg = tmp_path / "knots.yaml"
    write_config(cfg)
    rng = np.random.default_rng(9)
    # Inside and outside the knot range on both sides, plus the knots themselves.
    flexion = np.concatenate([rng.uniform(-0.9, 3.0, 195), FLEXION])
    proc = subprocess.run(
        [leg_dh_bin, "coupling", "--config", str(cfg)],
        input="".join(f"{float(v)!r}\n" for v in flexion),
        capture_output=True, text=True, check=True, timeout=60,
    )
    assert proc.stderr == ""
    rows = list(csv.DictReader(proc.stdout.splitlines()))
    assert len(rows) == len(flexion)
    assert list(rows[0]) == ["knee_flexion", "knee_sliding", "knee_medial", "knee_gap"]
    got_x = np.array([float(r["knee_flexion"]) for r in rows])
    assert np.array_equal(got_x, flexion)

    inside = (flexion >= FLEXION[0]) & (flexion <= FLEXION[-1])
    assert inside.sum() > 100 and (flexion < FLEXION[0]).sum() > 10 and (flexion > FLEXION[-1]).sum() > 10
    for name, values in CURVES.items():
        got = np.array([float(r[name]) for r in rows])
        want = PchipInterpolator(FLEXION, values, extrapolate=False)(flexion)
        assert not np.isnan(want[inside]).any()
        worst = float(np.max(np.abs(got[inside] - want[inside])))
        print(f"{name}: worst |leg_dh - scipy| inside = {worst:.3e}")
        assert worst < TOL, f"{name}: worst difference {worst:.3e}"
        # Flat outside: exactly the end knot values.
        assert np.all(got[flexion < FLEXION[0]] == values[0])
        assert np.all(got[flexion > FLEXION[-1]] == values[-1])
