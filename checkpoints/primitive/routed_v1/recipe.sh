#!/bin/bash
# Stage G (not shipped): the shipped primitive (stage E) fine-tuned by DAgger with two teachers — D's
# teacher (the shipped E's) for the clips it trained on, a leap specialist for the leaps, the high leaps
# and Laikago's fast crawl; codebook frozen, decoder and encoder anchored as stage F. Run from the repo root.
# The anchors are stage F's (runs/primitive/leap/*.npz; rebuilt by the first lines of stage F's recipe in
# docs/skill_log.md, fourteenth session: scripts/collect_decoder_anchor.py and collect_encoder_anchor.py).
set -e
P=src/quadinspect/pretrained/primitive/primitive.pt
L=runs/primitive/leap_teacher
G=runs/primitive/routed
LEAPS="a1_leap laikago_leap spirit40_leap a1_high_leap spirit40_high_leap laikago_fast_crawl"
INCLINE="--task.incline-share 0.5 --task.incline-deg-range 2 15 --task.incline-planes 16"
# 1. the leap specialist: stage F2's teacher, 600 PPO iterations on those six clips alone (≈ 20 min)
.venv/bin/quadinspect train primitive --out $L --resume --teacher-iterations 600 --student-iterations 1 $INCLINE \
  --teacher-init checkpoints/primitive/leap_v2/teacher/teacher.pt --task.clips $LEAPS
# 2. DAgger from the shipped primitive on the library less the two fast runs no teacher tracks (≈ 13 min);
#    the run's own teacher is D's (copied in as a finished 700-iteration teacher stage)
mkdir -p $G/teacher
[ -f $G/teacher/teacher.pt ] || cp checkpoints/primitive/incline_v1/teacher/teacher.pt $G/teacher/teacher.pt
.venv/bin/quadinspect train primitive --out $G --resume --teacher-iterations 700 --student-iterations 400 $INCLINE \
  --task.clips a1_backward a1_crawl a1_fast_crawl a1_flying_trot a1_high_leap a1_high_step a1_jump a1_leap a1_run a1_side_left a1_side_right a1_spin a1_spin_cw a1_turn_left a1_turn_right a1_walk laikago_backward laikago_crawl laikago_fast_crawl laikago_fast_run laikago_high_step laikago_jump laikago_leap laikago_run laikago_side_left laikago_side_right laikago_spin laikago_spin_cw laikago_turn_left laikago_turn_right laikago_walk spirit40_backward spirit40_flying_trot spirit40_high_leap spirit40_high_step spirit40_jump spirit40_leap spirit40_run spirit40_side_left spirit40_side_right spirit40_spin spirit40_spin_cw spirit40_turn_left spirit40_turn_right spirit40_walk \
  --student-init $P --dagger.freeze-codebook --dagger.anchor runs/primitive/leap/anchor.npz --dagger.anchor-weight 4 \
  --dagger.encoder-anchor runs/primitive/leap/encoder_anchor.npz --dagger.encoder-anchor-weight 4 \
  --dagger.second-teacher $L/teacher/teacher.pt --dagger.second-teacher-clips $LEAPS
.venv/bin/quadinspect eval primitive --checkpoint $G/student/student.pt --out $G/eval --no-tsne
