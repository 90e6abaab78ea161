#!/usr/bin/env bash
# The main job on the embedded default (simulated data): installs what is
# missing, builds Release, and reproduces every table and figure of the
# thesis with the quick profile (configs/reproduce/quick.yaml): simulate both
# scenarios, train the four models, evaluate, run the Table 4.1 sweep, write
# experiments/reproduce/quick/REPORT.md, and check it.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
build/teleintent reproduce --profile quick --fresh
build/teleintent reproduce --check experiments/reproduce/quick
echo "report: experiments/reproduce/quick/REPORT.md"
