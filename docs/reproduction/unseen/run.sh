#!/bin/sh
# figure5-left's schema processes on unseen seeds 1001-1020, 600 s each, two at a time:
#   sh docs/reproduction/unseen/run.sh OUT && python docs/reproduction/unseen/score.py collect OUT
# (a finished episode is kept: rerun the same command to continue a stopped run)
set -eu
out=${1:?usage: run.sh OUT}
mkdir -p "$out"
for seed in $(seq 1001 1020); do for k in serial continuous continuous-leaky; do echo "$k $seed"; done; done |
    xargs -P 2 -n 2 sh -c 'f="$0/$1-$2.json"; [ -s "$f" ] || { schemabot run "$1" --seed "$2" --json > "$f.tmp" && mv "$f.tmp" "$f"; }' "$out"
