#!/bin/bash
# Stage G5 (not shipped): stage G4's recipe (checkpoints/primitive/routed_v4/recipe.sh) with the decoder
# anchor at weight 48 instead of 12, to keep the four shipped skills nearer, on G4's anchors (collected
# afresh into ANCHORS when that folder lacks them). Run from the repo root.
set -e
G=runs/primitive/routed5 ANCHORS=${ANCHORS:-runs/primitive/routed4/anchors} ANCHOR_W=48 \
  bash checkpoints/primitive/routed_v4/recipe.sh
