#!/bin/bash
# Stage G6: the shipped stage F fine-tuned again by DAgger on all 47 library clips, with a leap specialist
# continued for 600 more PPO iterations (checkpoints/primitive/leap_teacher_v3/: the high leaps were what
# F still missed), the anchors collected afresh through F on the four skills it ships with, otherwise
# stage F's recipe (codebook frozen, decoder anchor at weight 48, encoder anchor at 4, three teachers
# routed by clip). Run from the repo root; every step resumes or is skipped once done.
set -e
P=${P:-src/quadinspect/pretrained/primitive/primitive.pt}
G=${G:-runs/primitive/routed6}
L=${L:-runs/primitive/leap_teacher_v3}
LEAPS="a1_leap laikago_leap spirit40_leap a1_high_leap spirit40_high_leap laikago_fast_crawl"
RUNS="a1_fast_run spirit40_fast_run laikago_fast_run"
INCLINE="--task.incline-share 0.5 --task.incline-deg-range 2 15 --task.incline-planes 16"
# 1. the leap specialist: leap_teacher_v2 (1200 iterations) warm-started for 600 more on its six clips
LEAP_T=checkpoints/primitive/leap_teacher_v3/teacher.pt
if [ ! -f $LEAP_T ]; then
  .venv/bin/quadinspect train primitive --out $L --resume --teacher-iterations 600 --student-iterations 1 $INCLINE \
    --teacher-init checkpoints/primitive/leap_teacher_v2/teacher.pt --task.clips $LEAPS
  LEAP_T=$L/teacher/teacher.pt
fi
# 2. anchors through F: the four shipped skills' states (384 k) and the skill teachers' encoder inputs
mkdir -p $G/teacher
[ -f $G/anchor.npz ] || .venv/bin/python scripts/collect_decoder_anchor.py --out $G/anchor.npz --steps 1500 --primitive $P
if [ ! -f $G/encoder_anchor.npz ]; then
  X=".venv/bin/python scripts/collect_encoder_anchor.py --out $G/encoder_anchor.part.npz --append --primitive $P"
  rm -f $G/encoder_anchor.part.npz
  $X --scenario flat --teacher.accel-mps2 2.0
  $X --scenario flat --speed-range 2 3 --teacher.accel-mps2 2.0
  $X --scenario holes --teacher.accel-mps2 2.0 --teacher.crawl-slow-m 0
  $X --scenario cubes --teacher.detour-from rays --teacher.gap-max-speed-mps 0 \
    --teacher.exclude-clips laikago_run a1_run a1_flying_trot spirit40_flying_trot
  mv $G/encoder_anchor.part.npz $G/encoder_anchor.npz
fi
# 3. DAgger from F (the run's own teacher is D's, copied in as a finished 700-iteration teacher stage)
[ -f $G/teacher/teacher.pt ] || cp checkpoints/primitive/incline_v1/teacher/teacher.pt $G/teacher/teacher.pt
CLIPS=$(.venv/bin/python -c "from quadinspect.motion.library import load_manifest; print(' '.join(e['name'] for e in load_manifest()))")
.venv/bin/quadinspect train primitive --out $G --resume --teacher-iterations 700 --student-iterations ${ITERS:-400} \
  $INCLINE --task.clips $CLIPS --student-init $P --dagger.freeze-codebook \
  --dagger.anchor $G/anchor.npz --dagger.anchor-weight ${ANCHOR_W:-48} \
  --dagger.encoder-anchor $G/encoder_anchor.npz --dagger.encoder-anchor-weight 4 \
  --dagger.second-teacher $LEAP_T --dagger.second-teacher-clips $LEAPS \
  --dagger.third-teacher checkpoints/primitive/fastrun_teacher_v1/teacher.pt --dagger.third-teacher-clips $RUNS
.venv/bin/quadinspect eval primitive --checkpoint $G/student/student.pt --out $G/eval --no-tsne
