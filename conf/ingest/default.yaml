# Raw-log ingestion (src/gompst/data/ingest.py; format in docs/raw-log-format.md).
joint_rate_hz: 125.0           # UR CB3 RTDE rate (nominal; ingest uses each log's median period)
pressure_rate_hz: 167.0        # Adafruit MPRLS rate (kept raw for onset detection)
# Folders holding one sub-folder per lift. Point this at a lab's own recordings to learn from
# hardware instead of the virtual cell (e.g. `-S 'ingest.raw_roots=[/lab/gompst-logs]'`).
raw_roots: ["${paths.raw}"]
# Smoothed differentiation of the joint stream: Savitzky-Golay (scipy.signal.savgol_filter).
# qdd = d/dt of actual_qd (diff_source: qd) or d2/dt2 of actual_q (diff_source: q), window in
# joint samples (5 x 8 ms = 40 ms), local polynomial order. Chosen by the error against the
# virtual cell's true specific force (`python stages/ingest.py --filter-sweep`, recorded in
# results/data/README.md); the running error is in results/data/ingest_summary.json. For a noisy
# hardware joint stream a longer window (9, order 3) trades bias for noise.
savgol_window: 5
savgol_polyorder: 3
diff_source: qd
# Validation tolerances [s]: largest gap between consecutive samples (dropped rows) and how far
# the two streams' ends may differ (a stream that stops early is a truncated log).
joint_max_gap_s: 0.030
pressure_max_gap_s: 0.050
coverage_tol_s: 0.050
