#!/usr/bin/env bash
# Integration test on a real single-node Slurm cluster on localhost (started with
# shared/tools/slurm-local.sh): a 4-shard `mmi check` of a small experiment submitted as a job
# array with its dependent merge, byte-identical to the one-machine check.json; then the merge's
# refusal of a missing shard; then a 2-shard `mmi sweep` (2 x 2 grid) through the cluster,
# byte-identical to the one-machine sweep.csv and sweep.json; then a 3-shard `mmi fragility`
# (plain Monte Carlo at two levels split by run ranges, the margin's bisection run whole in one
# task) through the cluster, byte-identical to the one-machine fragility.json. Run by .ci/run after
# `cargo test --release` (needs root).
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
tools=${SLURM_TOOLS:-$here/../shared/tools}
[ -f "$tools/slurm-local.sh" ] || tools=/work/shared/tools
[ -f "$tools/slurm-local.sh" ] || { echo "FAIL: shared/tools/slurm-local.sh not found"; exit 1; }
mmi=$here/target/release/mmi
work=$(mktemp -d)
export SLURM_LOCAL_DIR=$work/slurm
export SLURM_CONF=$SLURM_LOCAL_DIR/slurm.conf
cleanup() { bash "$tools/slurm-local.sh" stop >/dev/null 2>&1 || true; rm -rf "$work"; }
trap cleanup EXIT
bash "$tools/slurm-local.sh" install
bash "$tools/slurm-local.sh" start
cd "$here"
"$mmi" --quiet check tests/data/small.toml --plant rigid --no-figures --out "$work/whole" >/dev/null
"$mmi" --quiet slurm tests/data/small.toml --command check --shards 4 --plant rigid --out "$work/job" --submit
# wait for the array and the merge to leave the queue
for _ in $(seq 1 1200); do
  [ -z "$(squeue -h -o %i 2>/dev/null)" ] && break
  sleep 0.25
done
[ -z "$(squeue -h -o %i 2>/dev/null)" ] || { echo "FAIL: jobs still queued"; squeue; exit 1; }
for f in check.json runs.csv; do
  cmp "$work/whole/$f" "$work/job/result/$f" || { echo "FAIL: $f of the Slurm job array differs"; cat "$work"/job/logs/* || true; exit 1; }
done
echo "slurm: 4-shard job array merged, check.json and runs.csv identical to one machine"
# re-run one shard (as after a failure), then the merge again: the same result
rm "$work/job/parts/part-2-of-4.json"
jid=$(sbatch --parsable --array=2 "$work/job/array.sbatch")
for _ in $(seq 1 1200); do [ -z "$(squeue -h -j "${jid%%;*}" -o %i 2>/dev/null)" ] && break; sleep 0.25; done
mv "$work/job/result" "$work/first"
bash "$work/job/merge.sbatch"
cmp "$work/whole/check.json" "$work/job/result/check.json" || { echo "FAIL: re-run shard changed the result"; exit 1; }
echo "slurm: a re-run of shard 2 then merge completes the same result"
# the merge refuses a missing shard, naming it
rm "$work/job/parts/part-1-of-4.json"
if "$mmi" --quiet merge --no-figures --out "$work/bad" "$work"/job/parts/part-{0,2,3}-of-4.json 2>"$work/err"; then
  echo "FAIL: merge accepted a missing shard"; exit 1
fi
grep -q "missing shard(s) 1/4" "$work/err" || { echo "FAIL: refusal does not name the shard"; cat "$work/err"; exit 1; }
echo "slurm: merge refuses the missing shard 1/4"
# a sweep: 2 shards of a 2 x 2 grid through the cluster, merged by the dependent job
t_sweep=$SECONDS
grid=(--plant rigid --runs 2 --param controller.mmi.base.proximity=0.6:0.8:2 --param controller.mmi.actuator.proximity=0.5:0.7:2)
"$mmi" --quiet sweep tests/data/small.toml "${grid[@]}" --no-figures --out "$work/sweep-whole" >/dev/null
"$mmi" --quiet slurm tests/data/small.toml --command sweep --shards 2 "${grid[@]}" --out "$work/sweep-job" --submit
for _ in $(seq 1 1200); do
  [ -z "$(squeue -h -o %i 2>/dev/null)" ] && break
  sleep 0.25
done
[ -z "$(squeue -h -o %i 2>/dev/null)" ] || { echo "FAIL: sweep jobs still queued"; squeue; exit 1; }
for f in sweep.csv sweep.json; do
  cmp "$work/sweep-whole/$f" "$work/sweep-job/result/$f" || { echo "FAIL: $f of the Slurm sweep differs"; cat "$work"/sweep-job/logs/* || true; exit 1; }
done
echo "slurm: 2-shard sweep job array merged, sweep.csv and sweep.json identical to one machine ($((SECONDS - t_sweep)) s)"
# a fragility curve: 3 shards (two levels' runs by index ranges, the margin whole in task 0)
t_frag=$SECONDS
frag=(--plant rigid --levels 1,4 --runs 12 --method mc --margin-budget 5 --seed 5)
"$mmi" --quiet fragility tests/data/small.toml "${frag[@]}" --out "$work/frag-whole" >/dev/null
"$mmi" --quiet slurm tests/data/small.toml --command fragility --shards 3 "${frag[@]}" --out "$work/frag-job" --submit
for _ in $(seq 1 1200); do
  [ -z "$(squeue -h -o %i 2>/dev/null)" ] && break
  sleep 0.25
done
[ -z "$(squeue -h -o %i 2>/dev/null)" ] || { echo "FAIL: fragility jobs still queued"; squeue; exit 1; }
cmp "$work/frag-whole/fragility.json" "$work/frag-job/result/fragility.json" || { echo "FAIL: fragility.json of the Slurm job array differs"; cat "$work"/frag-job/logs/* || true; exit 1; }
echo "slurm: 3-shard fragility job array merged, fragility.json identical to one machine ($((SECONDS - t_frag)) s)"
echo "3 passed, 0 failed"
