#!/usr/bin/env bash
# The scale measurement of docs/montecarlo.md (issue 17's goals): wall time of `mmi check` on
# paper.toml (FE plant, every statistic, Theorem 2 included, figures written, as the goals count
# them) at RUNS and at MID_RUNS runs on 2 threads, the speedup of 2 threads over 1 at
# SPEEDUP_RUNS runs, and the peak memory (max RSS) at 1,000 and RUNS runs.
# The 10,000-run line also gives the system CPU time and the minor page faults: a run whose buffers
# the allocator hands back to the kernel and faults in again shows there (2026-12-25).
# Usage: benches/scale.sh [RUNS] [SPEEDUP_RUNS] [PLANT] [MID_RUNS]   (defaults 10000 500 fe 2000)
# NO_FIGURES=1 adds --no-figures (the measurements before 2026-12-18 were taken that way).
# REPEATS (default 3): the speedup's 1- and 2-thread runs are alternated that many times, and
# the speedup is the fastest 1-thread wall time over the fastest 2-thread one (this VM's speed
# drifts by 10-50 % within minutes, so one pair says more about the drift than the code); the
# median pair's ratio and the ratio of user CPU times (1 thread over 2, 1.0 when the second
# thread adds no work) are printed beside it.
# YARDSTICK: a bench binary of benches/closed_loop.rs (`cargo bench --bench closed_loop --no-run`
# prints its path; keep a copy of one build so the yardstick's code stays the same): if set, its
# `closed_loop_rigid_10s` is timed before and after, so a reading can be scaled by the VM's speed
# at the time (this VM's best is ~1.9-2.0 ms; the same code reads up to 3 ms in slow windows).
# Run from the repository root after `cargo build --release`; needs /usr/bin/time (GNU time).
set -euo pipefail
RUNS=${1:-10000}
SPEEDUP_RUNS=${2:-500}
PLANT=${3:-fe}
MID_RUNS=${4:-2000}
BIN=${MMI:-./target/release/mmi}
EXP=${EXPERIMENT:-experiments/paper.toml}
FIGS=()
if [ "${NO_FIGURES:-0}" = 1 ]; then FIGS=(--no-figures); fi
OUT=$(mktemp -d)
trap 'rm -rf "$OUT"' EXIT

# run THREADS N: prints "wall_s max_rss_kb user_cpu_s system_cpu_s minor_page_faults"
run() {
  RAYON_NUM_THREADS=$1 /usr/bin/time -f "%e %M %U %S %R" -o "$OUT/time" \
    "$BIN" --quiet check "$EXP" --plant "$PLANT" --runs "$2" --out "$OUT/check-$1-$2" "${FIGS[@]}" >/dev/null
  cat "$OUT/time"
}

yardstick() {
  if [ -n "${YARDSTICK:-}" ]; then
    echo "yardstick $1: $("$YARDSTICK" --bench '^closed_loop_rigid_10s$' --warm-up-time 1 \
      --measurement-time 2 2>&1 | grep -o 'time: *\[[^]]*\]')"
  fi
}

yardstick before
echo "load average before: $(cut -d' ' -f1-3 /proc/loadavg)"
read -r wall_big rss_big cpu_big sys_big flt_big < <(run 2 "$RUNS")
echo "$PLANT, $RUNS runs, 2 threads: wall ${wall_big} s, user CPU ${cpu_big} s, system CPU ${sys_big} s, minor page faults ${flt_big}, max RSS $((rss_big / 1024)) MB"
read -r wall_mid _ cpu_mid sys_mid _ < <(run 2 "$MID_RUNS")
echo "$PLANT, $MID_RUNS runs, 2 threads: wall ${wall_mid} s, user CPU ${cpu_mid} s, system CPU ${sys_mid} s"
read -r wall_1k rss_1k cpu_1k _ _ < <(run 2 1000)
echo "$PLANT, 1000 runs, 2 threads: wall ${wall_1k} s, user CPU ${cpu_1k} s, max RSS $((rss_1k / 1024)) MB"
echo "peak memory ${RUNS} vs 1000 runs: $(awk -v a="$rss_big" -v b="$rss_1k" 'BEGIN{printf "%+.1f %%", 100*(a-b)/b}')"
REPEATS=${REPEATS:-3}
: >"$OUT/s1"
: >"$OUT/s2"
for _ in $(seq "$REPEATS"); do
  run 1 "$SPEEDUP_RUNS" >>"$OUT/s1"
  run 2 "$SPEEDUP_RUNS" >>"$OUT/s2"
done
# fastest and median wall (column 1) and user CPU (column 3) of the REPEATS runs
pick() { sort -n -k"$2" "$1" | awk -v k="$2" -v i="$3" 'NR == i {print $k}'; }
mid=$(((REPEATS + 1) / 2))
w1=$(pick "$OUT/s1" 1 1); w2=$(pick "$OUT/s2" 1 1)
m1=$(pick "$OUT/s1" 1 "$mid"); m2=$(pick "$OUT/s2" 1 "$mid")
c1=$(pick "$OUT/s1" 3 1); c2=$(pick "$OUT/s2" 3 1)
echo "$PLANT, $SPEEDUP_RUNS runs, $REPEATS alternations: 1 thread $(cut -d' ' -f1 "$OUT/s1" | tr '\n' ' ')s, 2 threads $(cut -d' ' -f1 "$OUT/s2" | tr '\n' ' ')s"
echo "$PLANT, $SPEEDUP_RUNS runs: speedup $(awk -v a="$w1" -v b="$w2" 'BEGIN{printf "%.2f", a/b}') (fastest ${w1} / ${w2} s), medians $(awk -v a="$m1" -v b="$m2" 'BEGIN{printf "%.2f", a/b}'), user CPU 1 thread / 2 threads $(awk -v a="$c1" -v b="$c2" 'BEGIN{printf "%.2f", a/b}') (least ${c1} / ${c2} s)"
if cmp -s "$OUT/check-1-$SPEEDUP_RUNS/check.json" "$OUT/check-2-$SPEEDUP_RUNS/check.json"; then
  echo "check.json identical at 1 and 2 threads"
else
  echo "check.json DIFFERS between 1 and 2 threads" >&2
  exit 1
fi
echo "load average after: $(cut -d' ' -f1-3 /proc/loadavg)"
yardstick after
