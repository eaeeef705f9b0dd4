"""benchmarks.inspection: the summary puts the variants side by side and its ratios are the
matched cover's over the baseline's (synthetic rows; the benchmark itself is not run here)."""

from __future__ import annotations

from tentacle.benchmarks import inspection as bench


def _row(part, seed, variant, views, duration, fraction):
    return {"part": part, "seed": seed, "variant": variant, "samples": 100, "coverable": 50,
            "covered": int(50 * fraction), "coverage_fraction": fraction, "views": views,
            "views_skipped": 0, "ruckig_duration_s": duration, "planning_time_s": 1.0,
            "certified": True, "load_1m": 0.0}


def test_summary_ratios_and_markdown(tmp_path):
    rows = [_row("torus", s, v, n, d, f) for s in (0, 1, 2) for v, n, d, f in
            (("cover", 10, 60.0, 0.96), ("baseline", 5, 40.0, 0.5), ("matched", 2 + s, 10.0, 0.5))]
    (s,) = bench.summarise(rows)
    assert s["matched_views"] == 3 and s["views_ratio"] == 3 / 5
    assert s["duration_ratio"] == 10.0 / 40.0 and s["cover_coverage_fraction"] == 0.96
    text = bench.markdown([s])
    assert "| torus | 96.0%, 10, 60.0, 1.0 | 50.0%, 5, 40.0, 1.0 | 3 (0.60x), 10.0 (0.25x) |" in text
    path = tmp_path / "rows.csv"
    bench._write(rows, path)
    assert bench.summarise(bench._read(path)) == [s]
