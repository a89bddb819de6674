#!/bin/bash
# Stage G4 (not shipped): the shipped primitive (stage E) fine-tuned by DAgger with three teachers — D's
# teacher (the shipped E's) for the clips it trained on, the leap specialist (checkpoints/primitive/
# leap_teacher_v2/) for the leaps, the high leaps and Laikago's fast crawl, the fast-run specialist
# (checkpoints/primitive/fastrun_teacher_v1/) for the three fast runs; codebook frozen, decoder and
# encoder anchored as stages F–G3 (decoder at weight 12 as G3). The 47-clip library. Run from the repo root.
set -e
P=src/quadinspect/pretrained/primitive/primitive.pt
# G, ANCHORS and ANCHOR_W override the run folder, the anchors' folder and the decoder anchor's weight
# (stage G5's recipe runs this one with weight 48).
G=${G:-runs/primitive/routed4}
A=${ANCHORS:-$G/anchors}
LEAPS="a1_leap laikago_leap spirit40_leap a1_high_leap spirit40_high_leap laikago_fast_crawl"
RUNS="a1_fast_run spirit40_fast_run laikago_fast_run"
mkdir -p $A $G/teacher
# 1. anchors: the four shipped skills through the shipped primitive (384 k states), and the skill teachers'
#    encoder inputs with their training flags (4 × 48 k)
[ -f $A/anchor.npz ] || .venv/bin/python scripts/collect_decoder_anchor.py --out $A/anchor.npz --steps 1500
if [ ! -f $A/encoder_anchor.npz ]; then
  E=".venv/bin/python scripts/collect_encoder_anchor.py --out $A/encoder_anchor.tmp.npz"
  $E --scenario flat --teacher.accel-mps2 2.0
  $E --append --scenario flat --speed-range 2 3 --teacher.accel-mps2 2.0
  $E --append --scenario holes --teacher.accel-mps2 2.0 --teacher.crawl-slow-m 0
  $E --append --scenario cubes --teacher.detour-from rays --teacher.gap-max-speed-mps 0 \
    --teacher.exclude-clips laikago_run a1_run a1_flying_trot spirit40_flying_trot
  mv $A/encoder_anchor.tmp.npz $A/encoder_anchor.npz
fi
# 2. DAgger from the shipped primitive on every library clip (the run's own teacher is D's, copied in as a
#    finished 700-iteration teacher stage)
[ -f $G/teacher/teacher.pt ] || cp checkpoints/primitive/incline_v1/teacher/teacher.pt $G/teacher/teacher.pt
CLIPS=$(.venv/bin/python -c "from quadinspect.motion.library import load_manifest; print(' '.join(e['name'] for e in load_manifest()))")
.venv/bin/quadinspect train primitive --out $G --resume --teacher-iterations 700 --student-iterations ${ITERS:-400} \
  --task.incline-share 0.5 --task.incline-deg-range 2 15 --task.incline-planes 16 --task.clips $CLIPS \
  --student-init $P --dagger.freeze-codebook --dagger.anchor $A/anchor.npz --dagger.anchor-weight ${ANCHOR_W:-12} \
  --dagger.encoder-anchor $A/encoder_anchor.npz --dagger.encoder-anchor-weight 4 \
  --dagger.second-teacher checkpoints/primitive/leap_teacher_v2/teacher.pt --dagger.second-teacher-clips $LEAPS \
  --dagger.third-teacher checkpoints/primitive/fastrun_teacher_v1/teacher.pt --dagger.third-teacher-clips $RUNS
.venv/bin/quadinspect eval primitive --checkpoint $G/student/student.pt --out $G/eval --no-tsne
