#!/usr/bin/env bash
# Regenerate the README's screenshots: recordings opened in the real Rerun viewer.
#
# usage: docs/images/make_screenshots.sh            (from the repository root, venv active)
#
# Makes, under docs/images/:
#   robotdata1.png, robotdata1_015.png, robotdata1_050.png, robotdata1_100.png
#       `mcl run robotdata1` (defaults, seed 0) at the start, at 15 % of the log (just
#       converged), halfway and at the end;
#   comparison_100.png    `mcl batch robotdata1 --seeds 0-2` + `mcl report`: the comparison
#                         recording at the end of the log;
#   simulated_100.png     `mcl simulate --profile turtlebot4` (seed 1) + `mcl run`: a robot's bag.
#
# Needs: the project installed (the `mcl` command and rerun-sdk, which ships the viewer) and,
# to render without a display or GPU, Mesa's software Vulkan (Debian: mesa-vulkan-drivers,
# libvulkan1; screenshot_rrd.sh beside this script installs them with apt-get if missing).
# Takes a few minutes on two cores. Outputs go to a temporary folder; only the PNGs are kept.
set -euo pipefail

HERE=$(cd "$(dirname "$0")" && pwd)
SHOT="$HERE/screenshot_rrd.sh"
WORK=$(mktemp -d /tmp/mcl-screenshots.XXXXXX)
trap 'rm -rf "$WORK"' EXIT
export WINDOW_SIZE=${WINDOW_SIZE:-1600x1000}

echo "robotdata1 ..." >&2
mcl run robotdata1 --seed 0 -o "$WORK/robotdata1.rrd" --no-progress
"$SHOT" "$WORK/robotdata1.rrd" "$WORK/robotdata1.png" 0.15 0.5 1.0

echo "batch comparison ..." >&2
mcl batch robotdata1 --seeds 0-2 -o "$WORK/results" --no-progress >/dev/null
mcl report "$WORK/results" >/dev/null
"$SHOT" "$WORK/results/comparison.rrd" "$WORK/comparison.png" 1.0

echo "simulated robot's bag ..." >&2
mcl simulate --profile turtlebot4 -o "$WORK/simulated" --seed 1 --no-progress >/dev/null
mcl run "$WORK/simulated" --map "$WORK/simulated.yaml" --seed 0 -o "$WORK/simulated.rrd" \
    --no-progress
"$SHOT" "$WORK/simulated.rrd" "$WORK/simulated.png" 1.0

for f in robotdata1.png robotdata1_015.png robotdata1_050.png robotdata1_100.png \
         comparison_100.png simulated_100.png; do
    cp "$WORK/$f" "$HERE/$f"
done
echo "wrote $HERE/{robotdata1,robotdata1_015,robotdata1_050,robotdata1_100,comparison_100,simulated_100}.png" >&2
