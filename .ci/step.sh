#!/usr/bin/env bash
# One set-up step as one line: "name ... done (N s)". The step's own output (pip's notices, the
# build backend's, apt's) goes to the log; on failure its last lines are shown and the log named.
log=$1
name=$2
shift 2
start=$(date +%s)
printf '%s ... ' "$name"
echo "=== $name: $*" >>"$log"
if "$@" >>"$log" 2>&1; then
  echo "done ($(( $(date +%s) - start )) s)"
else
  code=$?
  echo "FAILED (exit $code)"
  echo "--- the last lines of $log:" >&2
  tail -n 25 "$log" >&2
  echo "--- the whole set-up log: $log" >&2
  exit "$code"
fi
