# Localize a log on every push and keep the results as artifacts.
#
# Copy to .github/workflows/localize.yml. Set LOG to a bundled log name (robotdata1..5), a
# course log or a ROS 2 MCAP in your repository; set MAP for a log whose map is not in it (a
# bee-map .dat or a ROS map.yaml). The job fails when the run did not localize: `mcl run
# --require-localized` exits 3 then (1 means bad input).
name: localize

on:
  push:
  pull_request:
  workflow_dispatch:

env:
  LOG: robotdata1
  MAP: ""                 # e.g. maps/floor2.yaml; empty: the MCAP's /map or the bundled Wean map
  SEEDS: "0-2"            # the seeds of the batch that draws the plots
  MCL_CACHE_DIR: ${{ github.workspace }}/.cache/wean-mcl   # range tables (about 83 MiB per map)
  NUMBA_CACHE_DIR: ${{ github.workspace }}/.cache/numba    # compiled kernels (a few MiB)
  MPLBACKEND: Agg

jobs:
  localize:
    runs-on: ubuntu-latest
    timeout-minutes: 30
    steps:
      - uses: actions/checkout@v4

      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
          cache: pip

      # Without these caches the first run compiles every Numba kernel (about half a minute)
      # and builds the map's range table (a few seconds).
      - uses: actions/cache@v4
        with:
          path: |
            .cache/wean-mcl
            .cache/numba
          key: mcl-${{ runner.os }}-py3.11-${{ hashFiles('pyproject.toml', 'mcl/**/*.py') }}
          restore-keys: mcl-${{ runner.os }}-py3.11-

      - name: Install
        run: |
          python -m pip install --upgrade pip
          python -m pip install .
          rerun analytics disable || true

      - name: Localize
        run: |
          mkdir -p out
          map_args=()
          if [ -n "$MAP" ]; then map_args=(--map "$MAP"); fi
          set +e
          mcl run "$LOG" "${map_args[@]}" -o out/run.rrd --trajectory out/run.tum \
            --summary-json out/run.summary.json --no-progress --require-localized
          rc=$?
          set -e
          if [ "$rc" -eq 3 ]; then
            echo "::error::$LOG did not localize (see out/run.summary.json)"
          elif [ "$rc" -ne 0 ]; then
            echo "::error::mcl run failed with exit status $rc"
          fi
          python - <<'PY'
          import json, os
          s = json.load(open("out/run.summary.json"))
          c = s["criteria"]
          x, y, theta = s["final_pose"]
          lines = [
              f"## mcl run {s['log']}",
              "",
              "| localized | converged | median scan agreement (last 80%) | jumps | final pose |",
              "|---|---|---|---|---|",
              f"| {s['localized']} | {s['converged']} | {s['scan_agreement_median_last80']:.3f}"
              f" (>= {c['min_median_scan_agreement']}) | {s['n_jumps']} |"
              f" {x:.2f} m, {y:.2f} m, {theta:.3f} rad |",
          ]
          open("out/run.summary.md", "w").write("\n".join(lines) + "\n")
          with open(os.environ["GITHUB_STEP_SUMMARY"], "a") as f:
              f.write("\n".join(lines) + "\n")
          PY
          exit "$rc"

      # A few seeds of the same log on Dask: summary.csv, summary.md, plots/*.png and
      # comparison.rrd (every seed's trajectory on the map).
      - name: Batch over seeds (plots)
        if: always()
        run: |
          map_args=()
          if [ -n "$MAP" ]; then map_args=(--map "$MAP"); fi
          mcl batch "$LOG" "${map_args[@]}" --seeds "$SEEDS" -o out/batch --no-progress
          cat out/batch/summary.md >> "$GITHUB_STEP_SUMMARY"

      - uses: actions/upload-artifact@v4
        if: always()
        with:
          name: mcl-results
          path: |
            out/run.rrd
            out/run.tum
            out/run.summary.json
            out/run.summary.md
            out/batch/summary.csv
            out/batch/summary.md
            out/batch/plots/
            out/batch/comparison.rrd
          if-no-files-found: warn
