#!/usr/bin/env bash
# Rebuild a shipped policy from nothing: demonstrations, held-out episodes, training, evaluation.
# Every step continues where it stopped when run again (collection and evaluation resume by slot,
# training with --resume from its last checkpoint), so the recipe can run in pieces.
#
#   recipes/policies.sh moo          # MOO, the shipped miniowl's masks in the loop
#   recipes/policies.sh rt1          # RT-1 (no mask: the full instruction)
#   recipes/policies.sh vima_like    # VIMA-like (the mask as prompt tokens)
#   recipes/policies.sh moo-oracle   # MOO with ground-truth masks (the upper bound)
#   recipes/policies.sh moo-nomask   # MOO with an all-zero mask (the no-grounding control)
#
# Environment: MOO (the command, default `moo`), WORKERS (default 2), STEPS (default 15000),
# DETECTOR (moo and vima_like: the masks to train with and to act with; default miniowl-v5 for moo,
# miniowl, version 4, for vima_like), TRAIN_ARGS (more `moo train` options, e.g. TRAIN_ARGS="--lr 5e-4";
# word-split), OBJECT_CROP (moo and its two controls: the object crop's size in pixels, default 32; 0: none), COLOUR_JITTER
# (the same three: one random light per training window, default 0.5), SKILL_WEIGHT (moo and its two controls: a skill
# drawn more often, default place_upright=2; none: every skill by its steps), GENERATED (moo and moo-oracle: 1, the
# default, collects 3,000 generated-object pick and move-near episodes into data/gen3k and draws a fifth of
# the windows from them; 0: none). GENERATED=0 rebuilds the previous release; with SKILL_WEIGHT=none as
# well the one before it; DETECTOR=miniowl COLOUR_JITTER=0 as well the one before that; with
# OBJECT_CROP=0 as well, the one before that.
set -euo pipefail
name=${1:?usage: recipes/policies.sh moo|rt1|vima_like|moo-oracle|moo-nomask}
MOO=${MOO:-moo}
WORKERS=${WORKERS:-2}
STEPS=${STEPS:-15000}
OBJECT_CROP=${OBJECT_CROP:-32}
COLOUR_JITTER=${COLOUR_JITTER:-0.5}
SKILL_WEIGHT=${SKILL_WEIGHT:-place_upright=2}
GENERATED=${GENERATED:-1}
# Each policy is evaluated with the detector whose masks it trained on: MOO miniowl version 5
# (miniowl-v5), VIMA-like version 4 (miniowl); an earlier MOO release trained with version 2's
# (DETECTOR=miniowl-v2 OBJECT_CROP=0 COLOUR_JITTER=0 rebuilds that recipe).
case "$name" in
  moo)        kind=moo;       detector=${DETECTOR:-miniowl-v5}; eval_detector=$detector ;;
  rt1)        kind=rt1;       detector=miniowl;    eval_detector=miniowl ;;  # RT-1 reads no mask; the detector is not used
  vima_like)  kind=vima_like; detector=${DETECTOR:-miniowl}; eval_detector=$detector ;;
  moo-oracle) kind=moo;       detector=oracle;     eval_detector=oracle ;;
  moo-nomask) kind=moo;       detector=none;       eval_detector=none ;;  # no boxes either: the lift tokens read zeros
  *) echo "unknown recipe $name: moo, rt1, vima_like, moo-oracle or moo-nomask" >&2; exit 2 ;;
esac

# 1. demonstrations (seed 0) and held-out validation episodes (seed 1): about 27 minutes on 2 cores
$MOO collect --out data/paper10k --mix paper --episodes 10000 --workers "$WORKERS" --seed 0 --noise 0.01
$MOO collect --out data/val --mix paper --episodes 300 --workers "$WORKERS" --seed 1 --noise 0.01
data=(--data data/paper10k)
if { [ "$name" = moo ] || [ "$name" = moo-oracle ]; } && [ "$GENERATED" != 0 ]; then
  # procedural objects (new shapes, colours and names from the training builders): about 4 minutes
  $MOO collect --out data/gen3k --skills pick,move_near --split generated --generated 1000 --episodes 3000 \
    --workers "$WORKERS" --seed 0 --noise 0.01
  data=(--data data/paper10k data/gen3k --data-share 0.8 0.2)
fi

# 2. behaviour cloning, one frame of history and the gripper token, validation every 1000 steps;
#    MOO's dot tokens also read where each object stands (--lift-tokens: its box lifted onto the table),
#    and the shipped MOO a full-resolution crop around its first object's dot (--object-crop 32) and one
#    random light per window (--colour-jitter 0.5), place-upright drawn twice as often
#    (--skill-weight place_upright=2), a fifth of its windows from the generated-object episodes. The oracle
#    control has the shipped recipe, its masks and boxes aside (the simulator's: runs/moo-oracle-gen). The no-mask
#    control has the previous release's recipe (no generated episodes), its masks aside (with no dot its
#    object crop is the image's centre)
run=runs/$name
lift=()
if [ "$kind" = moo ]; then  # moo and its two controls
  lift=(--lift-tokens)
  [ "$OBJECT_CROP" != 0 ] && lift+=(--object-crop "$OBJECT_CROP")
  [ "$COLOUR_JITTER" != 0 ] && lift+=(--colour-jitter "$COLOUR_JITTER")
fi
{ [ "$name" = moo ] || [ "$name" = moo-oracle ] || [ "$name" = moo-nomask ]; } && [ "$SKILL_WEIGHT" != none ] && lift+=(--skill-weight "$SKILL_WEIGHT")
resume=()
[ -f "$run/train_state.pt" ] && resume=(--resume)
$MOO train "${data[@]}" --val-data data/val --policy "$kind" --preset moo-cpu --history 1 --gripper-token "${lift[@]}" --steps "$STEPS" \
  --batch 32 --threads 2 --save-every 500 --keep-every 2500 --val-every 1000 --detector "$detector" --out "$run" "${resume[@]}" ${TRAIN_ARGS:-}

# 3. closed loop: five skills x three splits x 50 episodes, with the detector each trained with (the controls: their own mask source)
$MOO eval --policy "$run" --skills all --episodes 50 --workers "$WORKERS" --detector "$eval_detector" --out "results/$name"
