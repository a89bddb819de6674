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
#   E. the skill teachers' encoder back: D's fine-tune retrained the encoder and the teachers lost
#      their fast gaits, so D's decoder gets C's encoder (scripts/splice_encoder.py), and 300 more
#      DAgger iterations (D's teacher) train both with the decoder anchored to the shipped skills'
#      actions through it (all four skills) and the encoder anchored to C's latents on what the
#      skill teachers encode (scripts/collect_encoder_anchor.py: flat, fast flat, holes, cubes);
#   F. the gaits E never tracked (the leaps, the high leaps, Laikago's fast crawl, the fast runs): 400
#      DAgger iterations from E on all 47 library clips, codebook frozen, each env labelled by the
#      teacher of the clip it plays — D's teacher for the clips it trained on, the committed leap
#      specialist (checkpoints/primitive/leap_teacher_v2/) and fast-run specialist
#      (checkpoints/primitive/fastrun_teacher_v1/; each folder says how it was trained) for theirs —
#      with the decoder anchored (weight 48) to E's actions on the four shipped skills' states and the
#      encoder to E's latents on the skill teachers' inputs, so the skills decode through F as through E;
#   G. evaluation (every clip from its first frame, 6 frictions each) and copy into the package.
#
# Budget measured here: A ≈ 20 min, B ≈ 35 min, C ≈ 8 + 9 min, D ≈ 24 + 2 + 8 min, E ≈ 4 + 12 min,
# F ≈ 6 + 14 min (2 cores).
# The shipped stage C started from the committed B teacher at 2000 iterations
# (TEACHER_INIT=checkpoints/primitive/full/teacher/teacher.pt STUDENT_INIT=checkpoints/primitive/v3_shipped/primitive.pt);
# the shipped stage D from the committed C teacher (checkpoints/primitive/v4/teacher/teacher.pt) and
# C primitive (checkpoints/primitive/v4_shipped/primitive.pt), its teacher stopped at 300 and resumed to 700.
# The shipped stage E spliced the committed D primitive (checkpoints/primitive/incline_v3/primitive.pt,
# RUN_D=... with that file as $D/student/student.pt) and took its decoder anchor through the four shipped
# skills of the time (checkpoints/primitive/incline_v5/). The shipped stage F fine-tuned the shipped E
# (STUDENT_INIT_F, default the package's primitive.pt before this stage overwrites it: keep a copy at
# checkpoints/primitive/stage_e/primitive.pt) and is kept as checkpoints/primitive/routed_v5/.
set -euo pipefail
cd "$(dirname "$0")/.."
QI=.venv/bin/quadinspect
A=${RUN_A:-runs/primitive/main}
B=${RUN_B:-runs/primitive/full}
C=${RUN_C:-runs/primitive/v4}
D=${RUN_D:-runs/primitive/incline}
E=${RUN_E:-runs/primitive/encoder}
F=${RUN_F:-runs/primitive/routed5}
STUDENT_INIT_F=${STUDENT_INIT_F:-checkpoints/primitive/stage_e/primitive.pt}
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
  --dagger.freeze-codebook --dagger.anchor "$D/anchor.npz" --dagger.anchor-weight 4

mkdir -p "$E/teacher"
[ -f "$E/spliced.pt" ] || .venv/bin/python scripts/splice_encoder.py --encoder-from "$STUDENT_INIT_D" \
  --rest-from "$D/student/student.pt" --out "$E/spliced.pt"
[ -f "$E/anchor.npz" ] || .venv/bin/python scripts/collect_decoder_anchor.py --out "$E/anchor.npz" \
  --envs 32 --steps 3000 --scenarios flat holes cubes rough --primitive "$E/spliced.pt"
if [ ! -f "$E/encoder_anchor.npz" ]; then
  X=(.venv/bin/python scripts/collect_encoder_anchor.py --out "$E/encoder_anchor.part.npz" --append
     --steps 1500 --envs 32 --primitive "$STUDENT_INIT_D")
  rm -f "$E/encoder_anchor.part.npz"
  "${X[@]}" --scenario flat --seed 0 --teacher.accel-mps2 2.0
  "${X[@]}" --scenario flat --seed 1 --speed-range 2 3 --teacher.accel-mps2 2.0
  "${X[@]}" --scenario holes --seed 2 --teacher.accel-mps2 2.0 --teacher.crawl-slow-m 0
  "${X[@]}" --scenario cubes --seed 3 --teacher.detour-from rays --teacher.gap-max-speed-mps 0 \
    --teacher.exclude-clips laikago_run a1_run a1_flying_trot spirit40_flying_trot
  mv "$E/encoder_anchor.part.npz" "$E/encoder_anchor.npz"
fi
# E imitates with D's teacher: its finished teacher stage is taken over as it is.
[ -f "$E/teacher/teacher.pt" ] || cp "$D/teacher/teacher.pt" "$E/teacher/teacher.pt"
"$QI" train primitive --out "$E" --resume --teacher-iterations 700 --student-iterations 300 \
  --task.incline-share 0.5 --task.incline-deg-range 2 15 --task.incline-planes 16 \
  --teacher-init "${TEACHER_INIT_D:-$C/teacher/teacher.pt}" --student-init "$E/spliced.pt" \
  --dagger.freeze-codebook --dagger.anchor "$E/anchor.npz" --dagger.anchor-weight 4 \
  --dagger.encoder-anchor "$E/encoder_anchor.npz" --dagger.encoder-anchor-weight 4
[ -f "$STUDENT_INIT_F" ] || STUDENT_INIT_F="$E/student/student.pt"

# F: every library clip, three teachers routed by clip
LEAPS=(a1_leap laikago_leap spirit40_leap a1_high_leap spirit40_high_leap laikago_fast_crawl)
RUNS=(a1_fast_run spirit40_fast_run laikago_fast_run)
mkdir -p "$F/teacher"
[ -f "$F/anchor.npz" ] || .venv/bin/python scripts/collect_decoder_anchor.py --out "$F/anchor.npz" \
  --steps 1500 --primitive "$STUDENT_INIT_F"
if [ ! -f "$F/encoder_anchor.npz" ]; then
  X=(.venv/bin/python scripts/collect_encoder_anchor.py --out "$F/encoder_anchor.part.npz" --append
     --primitive "$STUDENT_INIT_F")
  rm -f "$F/encoder_anchor.part.npz"
  "${X[@]}" --scenario flat --teacher.accel-mps2 2.0
  "${X[@]}" --scenario flat --speed-range 2 3 --teacher.accel-mps2 2.0
  "${X[@]}" --scenario holes --teacher.accel-mps2 2.0 --teacher.crawl-slow-m 0
  "${X[@]}" --scenario cubes --teacher.detour-from rays --teacher.gap-max-speed-mps 0 \
    --teacher.exclude-clips laikago_run a1_run a1_flying_trot spirit40_flying_trot
  mv "$F/encoder_anchor.part.npz" "$F/encoder_anchor.npz"
fi
[ -f "$F/teacher/teacher.pt" ] || cp "$D/teacher/teacher.pt" "$F/teacher/teacher.pt"
mapfile -t ALL_CLIPS < <(.venv/bin/python -c \
  "from quadinspect.motion.library import load_manifest; print('\n'.join(e['name'] for e in load_manifest()))")
"$QI" train primitive --out "$F" --resume --teacher-iterations 700 --student-iterations 400 \
  --task.incline-share 0.5 --task.incline-deg-range 2 15 --task.incline-planes 16 --task.clips "${ALL_CLIPS[@]}" \
  --student-init "$STUDENT_INIT_F" --dagger.freeze-codebook \
  --dagger.anchor "$F/anchor.npz" --dagger.anchor-weight 48 \
  --dagger.encoder-anchor "$F/encoder_anchor.npz" --dagger.encoder-anchor-weight 4 \
  --dagger.second-teacher checkpoints/primitive/leap_teacher_v2/teacher.pt --dagger.second-teacher-clips "${LEAPS[@]}" \
  --dagger.third-teacher checkpoints/primitive/fastrun_teacher_v1/teacher.pt --dagger.third-teacher-clips "${RUNS[@]}"
"$QI" eval primitive --checkpoint "$F/student/student.pt" --out "$F/eval"

mkdir -p "$DEST"
cp "$F/student/student.pt" "$DEST/primitive.pt"
cp "$F/eval/eval.json" "$F/eval/"*.png "$DEST/"
cp "$F/config.yaml" "$DEST/config.yaml"
cp "$B/teacher/progress.jsonl" "$DEST/progress_teacher.jsonl"
cp "$C/teacher/progress.jsonl" "$DEST/progress_teacher_stage_c.jsonl"
cp "$C/student/progress.jsonl" "$DEST/progress_student_stage_c.jsonl"
cp "$D/teacher/progress.jsonl" "$DEST/progress_teacher_stage_d.jsonl"
cp "$D/student/progress.jsonl" "$DEST/progress_student_stage_d.jsonl"
cp "$E/student/progress.jsonl" "$DEST/progress_student_stage_e.jsonl"
cp "$F/student/progress.jsonl" "$DEST/progress_student.jsonl"
du -sh "$DEST"
