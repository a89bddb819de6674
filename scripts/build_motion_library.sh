#!/usr/bin/env bash
# Build the shipped Go2 reference-motion library (paper Sec. II.A.1): each expert robot performs
# each gait in physics (capture, 120 fps), then every capture is retargeted onto Go2 by keypoint IK
# (Eq. 1) into src/quadinspect/motion/library/ with manifest.json and retarget_report.json.
#
#   scripts/build_motion_library.sh            # capture what is missing, retarget everything
#   RECAPTURE=1 scripts/build_motion_library.sh  # capture again even where a capture exists
#   ROBOTS="a1" GAITS="walk run" scripts/build_motion_library.sh
#
# Captures go to runs/motions/capture/<robot>_<gait>.npz + .json report (not shipped). A capture
# that is missing or whose report says the robot fell is left out of the library and listed at the end.
set -euo pipefail
cd "$(dirname "$0")/.."
QI=.venv/bin/quadinspect
CAPTURE=runs/motions/capture
LIB=src/quadinspect/motion/library
ROBOTS=${ROBOTS:-"a1 laikago spirit40"}
GAITS=${GAITS:-"walk run backward spin jump"}
CAPTURE_TIMEOUT=${CAPTURE_TIMEOUT:-1200}

mkdir -p "$CAPTURE" "$LIB"
clips=()
missing=()
for robot in $ROBOTS; do
  for gait in $GAITS; do
    file="$CAPTURE/${robot}_${gait}.npz"
    if [ ! -f "$file" ] || [ -n "${RECAPTURE:-}" ]; then
      echo "== capture $robot $gait"
      timeout "$CAPTURE_TIMEOUT" "$QI" motions capture --robot "$robot" --gait "$gait" --out "$CAPTURE" || true
    fi
    report="$CAPTURE/${robot}_${gait}.json"
    if [ -f "$file" ] && [ -f "$report" ] \
      && .venv/bin/python -c 'import json, sys; sys.exit(bool(json.load(open(sys.argv[1]))["fell"]))' "$report"; then
      clips+=("$file")
    else
      missing+=("${robot}_${gait}")
    fi
  done
done

if [ ${#clips[@]} -eq 0 ]; then
  echo "no captures in $CAPTURE; nothing to retarget" >&2
  exit 1
fi
# The library holds exactly this build: drop clips from earlier builds first.
rm -f "$LIB"/*.npz "$LIB/manifest.json" "$LIB/retarget_report.json"
"$QI" motions retarget "${clips[@]}" --out "$LIB"
du -sh "$LIB"
if [ ${#missing[@]} -gt 0 ]; then
  echo "missing or fallen captures (not in the library): ${missing[*]}" >&2
fi
