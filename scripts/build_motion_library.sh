#!/usr/bin/env bash
# Build the shipped Go2 reference-motion library (paper Sec. II.A.1): each expert robot performs
# each gait in physics (capture, 120 fps), then every capture is retargeted onto Go2 by keypoint IK
# (Eq. 1) into src/quadinspect/motion/library/ with manifest.json and retarget_report.json.
#
#   scripts/build_motion_library.sh              # add what is missing: capture + retarget only the
#                                                # clips the library lacks; existing clips stay as
#                                                # they are (byte for byte), manifest/report merged
#   REBUILD=1 scripts/build_motion_library.sh    # from scratch: empty the library, capture what is
#                                                # missing in runs/, retarget every capture
#   RECAPTURE=1 scripts/build_motion_library.sh  # REBUILD, capturing again even where a capture exists
#   ROBOTS="a1" GAITS="walk run" scripts/build_motion_library.sh
#
# Captures go to runs/motions/capture/<robot>_<gait>.npz + .json report (not shipped). A capture
# that is missing, fell, missed its commanded speed/yaw rate (report "within_tolerance") or still holds
# the start of its gait (report "steady_start") is left
# out of the library and listed at the end. Per-robot gait parameters (crawl height, fast-run speed)
# are command-line parameters of `motions capture` (PARAMS below), not code.
set -euo pipefail
cd "$(dirname "$0")/.."
QI=.venv/bin/quadinspect
CAPTURE=runs/motions/capture
LIB=src/quadinspect/motion/library
ROBOTS=${ROBOTS:-"a1 laikago spirit40"}
GAITS=${GAITS:-"walk run backward spin jump crawl fast_run turn_left turn_right side_left side_right spin_cw high_step flying_trot fast_crawl leap high_leap"}
CAPTURE_TIMEOUT=${CAPTURE_TIMEOUT:-1200}
[ -n "${RECAPTURE:-}" ] && REBUILD=1
# Pairs left out (issue 10): Spirit40 has no crawl that is both steady and under the holes envelope.
# At 0.5 h0 (duty 0.65, period 1.4) it trots straight at 0.40 m/s but its Go2 clip peaks at 0.268 m
# (its keypoint floor is 24 mm); at 0.44 h0 a knee winds past 2π, at 0.40-0.42 h0 it falls; at 0.55-0.6
# h0 it slides sideways (0.3-1.1 m/s) with the default timing.
# With swing 0.08 h0 at 0.48 / 0.46 h0 (duty 0.65, period 1.4) it crawls straight at 0.40 m/s but peaks at
# 0.324 / 0.359 m on Go2 (rear knees up behind the body); longer, more supported cycles miss the speed.
# Laikago's flying trot (1.5 m/s) retargets to 1.27 m/s on Go2, no faster than its run.
# Spirit40's fast crawl (0.5 h0, 0.8 m/s) slid sideways at 0.2 m/s and reached 0.66 m/s (outside
# tolerance), peaking at 0.51 m on Go2. Laikago's (0.4 h0, params below: 0.68 m/s on Go2, peak
# 0.238 m) was left out for the 15 MB budget until the clips were stored at float32 (14.8 → 6.6 MB).
# Laikago's high leap (1.0 m/s, apex 1.0 h0) is left out: it fell at every setting of benchmarks/motion/leap_envelope.py
# with apex 0.6 or 1.0 m/s; its leap (0.7 m/s, apex 0.3) is in.
SKIP=${SKIP:-"spirit40_crawl laikago_flying_trot spirit40_fast_crawl laikago_high_leap"}

# Gait parameters per robot where the gait's default does not fit (issue 10): the crawl's height
# keeps the retargeted Go2 under the holes envelope (every collision point < 0.24 m); the fast run
# is the fastest each robot sustains for 10 s.
params() {
  case "$1_$2" in
    laikago_crawl) echo "--params.body-height 0.4 --params.swing-height 0.08" ;;
    # A1 slid sideways (0.6-0.9 m/s) at 0.50 h0 with the default timing; a longer, more supported cycle
    # keeps it straight, and 0.48 h0 keeps its Go2 clip under 0.24 m (0.5 h0 peaks at 0.2404 m).
    a1_crawl) echo "--params.body-height 0.48 --params.duty 0.65 --params.period 1.2 --params.swing-height 0.08" ;;
    # The fast runs, Laikago's fast crawl and Spirit40's leap are recorded after 3 s of settling, not 1:
    # after 1 s their first second still held the start (the capture report's steady_start; A1's fast
    # run yawed ±2 rad/s and rode 6 cm high), and no policy tracked those clips from their first frame.
    a1_fast_run) echo "--params.speed 3.0 --settle-s 3" ;;
    spirit40_fast_run) echo "--params.speed 2.0 --settle-s 3" ;; # fell within 1.3 s at 2.5 and 3.0 m/s
    laikago_fast_run) echo "--params.speed ${LAIKAGO_FAST_RUN:-2.0} --settle-s 3" ;;
    spirit40_leap) echo "--settle-s 3" ;;
    # the fastest runs the shipped primitive tracks (6 of 6, untrained on them): Go2 2.35 and 1.86 m/s
    a1_flying_trot) echo "--params.speed 2.2" ;;
    spirit40_flying_trot) echo "--params.speed 1.8" ;;
    # at the default 0.5 h0 Laikago's Go2 clip peaks at 0.26 m; at 0.4 h0 0.238 m (0.68 m/s on Go2,
    # tracked 6 of 6); at 1.0 m/s (0.85 on Go2) it peaks at 0.27 m and the primitive tracks it 0 of 6
    laikago_fast_crawl) echo "--params.body-height 0.4 --settle-s 3" ;;
    *) echo "" ;;
  esac
}

ok_report() {
  .venv/bin/python -c 'import json, sys; r = json.load(open(sys.argv[1])); sys.exit(r["fell"] or not r["within_tolerance"] or not r.get("steady_start", True))' "$1"
}

mkdir -p "$CAPTURE" "$LIB"
if [ -n "${REBUILD:-}" ]; then
  rm -f "$LIB"/*.npz "$LIB/manifest.json" "$LIB/retarget_report.json"
fi
clips=()
missing=()
for robot in $ROBOTS; do
  for gait in $GAITS; do
    if [[ " $SKIP " == *" ${robot}_${gait} "* ]]; then
      continue
    fi
    if [ -f "$LIB/${robot}_${gait}.npz" ]; then
      continue # already in the library: never retargeted again without REBUILD
    fi
    file="$CAPTURE/${robot}_${gait}.npz"
    report="$CAPTURE/${robot}_${gait}.json"
    if [ ! -f "$file" ] || [ -n "${RECAPTURE:-}" ]; then
      echo "== capture $robot $gait $(params "$robot" "$gait")"
      # shellcheck disable=SC2046
      timeout "$CAPTURE_TIMEOUT" "$QI" motions capture --robot "$robot" --gait "$gait" --out "$CAPTURE" \
        $(params "$robot" "$gait") || true
    fi
    if [ -f "$file" ] && [ -f "$report" ] && ok_report "$report"; then
      clips+=("$file")
    else
      missing+=("${robot}_${gait}")
    fi
  done
done

if [ ${#clips[@]} -gt 0 ]; then
  "$QI" motions retarget "${clips[@]}" --out "$LIB" # merges into manifest.json and retarget_report.json
else
  echo "nothing new to retarget"
fi
du -sh "$LIB"
if [ ${#missing[@]} -gt 0 ]; then
  echo "missing, fallen or off-speed captures (not in the library): ${missing[*]}" >&2
fi
