#!/bin/bash
# Stage G3 (not shipped yet): stage G's recipe (checkpoints/primitive/routed_v1/recipe.sh) with the leap specialist
# continued to 1200 iterations (checkpoints/primitive/leap_teacher_v2/) and the decoder anchor at weight 12
# (G and G2: 4; G2 lost 18 points of the holes skill). Run from the repo root; the anchors are stage F's
# (runs/primitive/leap/*.npz, see routed_v1/recipe.sh).
set -e
G=runs/primitive/routed3
LEAPS="a1_leap laikago_leap spirit40_leap a1_high_leap spirit40_high_leap laikago_fast_crawl"
mkdir -p $G/teacher
[ -f $G/teacher/teacher.pt ] || cp checkpoints/primitive/incline_v1/teacher/teacher.pt $G/teacher/teacher.pt
.venv/bin/quadinspect train primitive --out $G --resume --teacher-iterations 700 --student-iterations 400 \
  --task.incline-share 0.5 --task.incline-deg-range 2 15 --task.incline-planes 16 \
  --task.clips $(.venv/bin/python -c "import yaml; print(' '.join(yaml.safe_load(open('checkpoints/primitive/routed_v3/config.yaml'))['task']['clips']))") \
  --student-init src/quadinspect/pretrained/primitive/primitive.pt --dagger.freeze-codebook \
  --dagger.anchor runs/primitive/leap/anchor.npz --dagger.anchor-weight 12 \
  --dagger.encoder-anchor runs/primitive/leap/encoder_anchor.npz --dagger.encoder-anchor-weight 4 \
  --dagger.second-teacher checkpoints/primitive/leap_teacher_v2/teacher.pt --dagger.second-teacher-clips $LEAPS
.venv/bin/quadinspect eval primitive --checkpoint $G/student/student.pt --out $G/eval --no-tsne
