# Shell helpers shared by the long benchmark scripts (tests/grid/pipeline.sh, tests/demo/benchmark720.sh).
# Source it after setting WORK: every step logs to WORK/logs/STEP.log, its start and end (with the load
# average, since these machines are shared) to WORK/logs/pipeline.log.
mkdir -p "$WORK/logs"
stamp() { echo "$(date +%T) $* (load $(cut -d' ' -f1-3 /proc/loadavg))" | tee -a "$WORK/logs/pipeline.log"; }
timed() { local name=$1; shift; local t0=$SECONDS; stamp "start $name: $*"; "$@" > "$WORK/logs/$name.log" 2>&1; stamp "done $name in $((SECONDS - t0)) s"; }
