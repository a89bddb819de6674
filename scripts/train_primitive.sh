#!/usr/bin/env bash
# Reproduce the shipped primitive (src/quadinspect/pretrained/primitive/) on this kind of machine.
# Every stage is resumable: rerun the script after an interruption and it continues where it stopped.
#
#   A. teacher PPO on the 15 five-gait clips, 250 iterations (the library had only these at first);
#   B. teacher PPO on all 31 library clips, warm-started from A, then DAgger into the VQ-VAE;
#   C. evaluation (every clip from its first frame, 6 frictions each) and copy into the package.
#
# Budget measured here: A ≈ 20 min, B ≈ 35 min (2 cores; more when the machine is shared).
set -euo pipefail
cd "$(dirname "$0")/.."
QI=.venv/bin/quadinspect
A=${RUN_A:-runs/primitive/main}
B=${RUN_B:-runs/primitive/full}
DEST=src/quadinspect/pretrained/primitive
FIVE_GAITS=()
for r in a1 laikago spirit40; do for g in backward jump run spin walk; do FIVE_GAITS+=("${r}_${g}"); done; done

# A run of B in progress (e.g. restored from checkpoints/primitive/, see the README) needs no stage A.
if [ -z "$(ls "$B"/teacher/checkpoints/model_*.pt 2>/dev/null)" ] && [ ! -f "$A/teacher/checkpoints/model_250.pt" ]; then
  # 900 planned iterations, stopped at 250 (the schedule of beta and sampler does not depend on the total)
  "$QI" train primitive --out "$A" --resume --teacher-iterations 250 --student-iterations 1 \
    --task.clips "${FIVE_GAITS[@]}" || true
fi
TEACHER_ITERATIONS=${TEACHER_ITERATIONS:-800}
"$QI" train primitive --out "$B" --resume --teacher-iterations "$TEACHER_ITERATIONS" --student-iterations 400 \
  --teacher-init "$A/teacher/checkpoints/model_250.pt"
"$QI" eval primitive --checkpoint "$B/student/student.pt" --out "$B/eval"

mkdir -p "$DEST"
cp "$B/student/student.pt" "$DEST/primitive.pt"
cp "$B/eval/eval.json" "$B/eval/"*.png "$DEST/"
cp "$B/config.yaml" "$DEST/config.yaml"
cp "$B/teacher/progress.jsonl" "$DEST/progress_teacher.jsonl"
cp "$B/student/progress.jsonl" "$DEST/progress_student.jsonl"
du -sh "$DEST"
