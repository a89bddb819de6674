#!/usr/bin/env bash
# Reproduce the shipped primitive (src/quadinspect/pretrained/primitive/) on this kind of machine.
# Every stage is resumable: rerun the script after an interruption and it continues where it stopped.
#
#   A. teacher PPO on the 15 five-gait clips, 250 iterations (the library had only these at first);
#   B. teacher PPO on the library's clips, warm-started from A, then DAgger into the VQ-VAE (the
#      library held 31 clips then);
#   C. 300 teacher iterations on the whole library (38 clips: crawl, clockwise spins and high steps
#      added) warm-started from B's teacher, then 400 DAgger iterations warm-started from B's VQ-VAE;
#   D. evaluation (every clip from its first frame, 6 frictions each) and copy into the package.
#
# Budget measured here: A ≈ 20 min, B ≈ 35 min, C ≈ 8 + 9 min (2 cores; more when shared).
# The shipped stage C started from the committed B teacher at 2000 iterations
# (TEACHER_INIT=checkpoints/primitive/full/teacher/teacher.pt STUDENT_INIT=checkpoints/primitive/v3_shipped/primitive.pt).
set -euo pipefail
cd "$(dirname "$0")/.."
QI=.venv/bin/quadinspect
A=${RUN_A:-runs/primitive/main}
B=${RUN_B:-runs/primitive/full}
C=${RUN_C:-runs/primitive/v4}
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
"$QI" train primitive --out "$C" --resume --teacher-iterations 300 --student-iterations 400 \
  --teacher-init "${TEACHER_INIT:-$B/teacher/teacher.pt}" --student-init "${STUDENT_INIT:-$B/student/student.pt}"
"$QI" eval primitive --checkpoint "$C/student/student.pt" --out "$C/eval"

mkdir -p "$DEST"
cp "$C/student/student.pt" "$DEST/primitive.pt"
cp "$C/eval/eval.json" "$C/eval/"*.png "$DEST/"
cp "$C/config.yaml" "$DEST/config.yaml"
cp "$B/teacher/progress.jsonl" "$DEST/progress_teacher.jsonl"
cp "$C/teacher/progress.jsonl" "$DEST/progress_teacher_stage_c.jsonl"
cp "$C/student/progress.jsonl" "$DEST/progress_student.jsonl"
du -sh "$DEST"
