#!/usr/bin/env bash
# Reproduce the shipped primitive (src/quadinspect/pretrained/primitive/) on this kind of machine.
# Every stage is resumable: rerun the script after an interruption and it continues where it stopped.
#
#   A. teacher PPO on the 15 five-gait clips, 250 iterations (the library had only these at first);
#   B. teacher PPO on the library's clips, warm-started from A, then DAgger into the VQ-VAE (the
#      library held 31 clips then);
#   C. 300 teacher iterations on the whole library (38 clips: crawl, clockwise spins and high steps
#      added) warm-started from B's teacher, then 400 DAgger iterations warm-started from B's VQ-VAE;
#   D. inclined ground: C's teacher warm-started onto half the envs on 2-15 deg planes (700 PPO
#      iterations), then 300 DAgger iterations from the primitive the shipped skills were trained on
#      (STUDENT_INIT_D, default the committed stage-C primitive) with its codebook frozen and its
#      decoder anchored to that primitive's actions on the states the shipped flat, holes and cubes
#      skills visit (scripts/collect_decoder_anchor.py), so those skills keep working through it;
#   E. evaluation (every clip from its first frame, 6 frictions each) and copy into the package.
#
# Budget measured here: A ≈ 20 min, B ≈ 35 min, C ≈ 8 + 9 min, D ≈ 24 + 2 + 8 min (2 cores).
# The shipped stage C started from the committed B teacher at 2000 iterations
# (TEACHER_INIT=checkpoints/primitive/full/teacher/teacher.pt STUDENT_INIT=checkpoints/primitive/v3_shipped/primitive.pt);
# the shipped stage D from the committed C teacher (checkpoints/primitive/v4/teacher/teacher.pt) and
# C primitive (checkpoints/primitive/v4_shipped/primitive.pt), its teacher stopped at 300 and resumed to 700.
set -euo pipefail
cd "$(dirname "$0")/.."
QI=.venv/bin/quadinspect
A=${RUN_A:-runs/primitive/main}
B=${RUN_B:-runs/primitive/full}
C=${RUN_C:-runs/primitive/v4}
D=${RUN_D:-runs/primitive/incline}
STUDENT_INIT_D=${STUDENT_INIT_D:-checkpoints/primitive/v4_shipped/primitive.pt}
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
[ -f "$D/anchor.npz" ] || .venv/bin/python scripts/collect_decoder_anchor.py --out "$D/anchor.npz" \
  --envs 32 --steps 3000 --scenarios flat holes cubes --primitive "$STUDENT_INIT_D"
"$QI" train primitive --out "$D" --resume --teacher-iterations 700 --student-iterations 300 \
  --task.incline-share 0.5 --task.incline-deg-range 2 15 --task.incline-planes 16 \
  --teacher-init "${TEACHER_INIT_D:-$C/teacher/teacher.pt}" --student-init "$STUDENT_INIT_D" \
  --dagger.freeze-codebook --dagger.anchor "$D/anchor.npz"
"$QI" eval primitive --checkpoint "$D/student/student.pt" --out "$D/eval"

mkdir -p "$DEST"
cp "$D/student/student.pt" "$DEST/primitive.pt"
cp "$D/eval/eval.json" "$D/eval/"*.png "$DEST/"
cp "$D/config.yaml" "$DEST/config.yaml"
cp "$B/teacher/progress.jsonl" "$DEST/progress_teacher.jsonl"
cp "$C/teacher/progress.jsonl" "$DEST/progress_teacher_stage_c.jsonl"
cp "$C/student/progress.jsonl" "$DEST/progress_student_stage_c.jsonl"
cp "$D/teacher/progress.jsonl" "$DEST/progress_teacher_stage_d.jsonl"
cp "$D/student/progress.jsonl" "$DEST/progress_student.jsonl"
du -sh "$DEST"
