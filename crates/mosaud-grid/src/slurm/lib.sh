# Shared by the stage scripts of `cargo xtask reproduce-figure1 --emit slurm` (sourced, not
# run). Written by mosaud-grid (crates/mosaud-grid/src/slurm/lib.sh); emitting again rewrites it.
#
# A stage script sets MOSAUD, WORKDIR, OUT and STAGE, picks its array task's step from its
# table (step, step_env, done_check, argv), sources this file and calls run_step. The done
# checks are the rules of mosaud_grid::status in shell, so that a compute node needs nothing
# but bash, awk and the `mosaud` binary:
#
#   file_exists PATH            the file exists (a generated dataset; written atomically)
#   skill_steps DIR STEPS       DIR/checkpoint.json has `step` >= STEPS
#   labels DIR                  DIR/labels/labels-*.safetensors no older than DIR/checkpoint.json
#   dynamics DIR SKILLS_DIR     DIR/dynamics.json's `skills_fingerprint` is SKILLS_DIR's `weights_sha256`
#   online_run RUN_DIR MAX      RUN_DIR/checkpoint/checkpoint.json has `env_step` > MAX, or there
#                               is no checkpoint and RUN_DIR/adopted.json is (a curve adopted from a record)
#
# Each returns 0 (done), 1 (not done; CHECK_NOTE says how far, e.g. `at 600/1200`) or 2 (a
# file is there but unreadable; CHECK_ERROR says which).
#
# State of the step: $OUT/states/<step>.json (temporary file + rename; one file per step, so
# array tasks never write the same file), merged into manifest.json by
# `cargo xtask reproduce-figure1 ... --dry-run`. Output of the command: appended to
# $OUT/logs/<step>.log, as the local runner does.

# The top-level value of key $2 of the JSON object in file $1: `s:TEXT` for a string (TEXT
# as written, escapes kept), `v:WORD` for a number, true, false or null; nothing when the key
# is not at the top level or its value is an object or array. Not a validator: the files it
# reads are written atomically by the `mosaud` commands.
json_top() {
    awk -v key="$2" '
    BEGIN { RS = "\001" }
    {
        s = $0; n = length(s); depth = 0; want_key = 0; k = ""; i = 1
        while (i <= n) {
            c = substr(s, i, 1)
            if (c == "\"") {
                j = i + 1; str = ""
                while (j <= n) {
                    d = substr(s, j, 1)
                    if (d == "\\") { str = str substr(s, j, 2); j += 2; continue }
                    if (d == "\"") break
                    str = str d; j++
                }
                i = j + 1
                if (depth == 1 && want_key) { k = str; want_key = 0; continue }
                if (depth == 1 && k == key) { print "s:" str; exit }
                continue
            }
            if (c == "{" || c == "[") { depth++; if (depth == 1) want_key = (c == "{"); i++; continue }
            if (c == "}" || c == "]") { depth--; i++; continue }
            if (c == "," && depth == 1) { want_key = 1; k = ""; i++; continue }
            if (c == ":" && depth == 1 && k == key) {
                rest = substr(s, i + 1)
                sub(/^[ \t\r\n]+/, "", rest)
                f = substr(rest, 1, 1)
                if (f != "\"" && f != "{" && f != "[" && match(rest, /^[^,}\] \t\r\n]+/)) {
                    print "v:" substr(rest, 1, RLENGTH); exit
                }
            }
            i++
        }
    }' "$1"
}

check_error() { CHECK_ERROR="$1: $2; delete it (or its run folder) to redo the step"; }

# A non-negative integer field $2 of file $1 into JSON_VALUE; 2 (with CHECK_ERROR) when not.
int_field() {
    JSON_VALUE=$(json_top "$1" "$2") || { check_error "$1" "cannot be read"; return 2; }
    case "$JSON_VALUE" in
        v:*) JSON_VALUE=${JSON_VALUE#v:} ;;
        *) JSON_VALUE="" ;;
    esac
    case "$JSON_VALUE" in
        '' | *[!0-9]*) check_error "$1" "\`$2\` is missing or not a non-negative integer"; return 2 ;;
    esac
}

# A string field $2 of file $1 into JSON_VALUE; 2 (with CHECK_ERROR) when there is none.
str_field() {
    JSON_VALUE=$(json_top "$1" "$2") || { check_error "$1" "cannot be read"; return 2; }
    case "$JSON_VALUE" in
        s:*) JSON_VALUE=${JSON_VALUE#s:} ;;
        *) check_error "$1" "\`$2\` is missing or not a string"; return 2 ;;
    esac
}

file_exists() { [ -f "$1" ]; }

skill_steps() {
    local meta="$1/checkpoint.json"
    [ -e "$meta" ] || return 1
    int_field "$meta" step || return 2
    [ "$JSON_VALUE" -ge "$2" ] && return 0
    CHECK_NOTE="at $JSON_VALUE/$2"
    return 1
}

labels() {
    local meta="$1/checkpoint.json" f
    [ -e "$meta" ] || return 1
    for f in "$1"/labels/labels-*.safetensors; do
        [ -e "$f" ] || continue
        # Done when the cache is no older than the checkpoint's metadata (status.rs: `>=`).
        [ "$meta" -nt "$f" ] || return 0
    done
    return 1
}

dynamics() {
    local meta="$1/dynamics.json" skills="$2/checkpoint.json" trained_on
    [ -e "$meta" ] || return 1
    str_field "$meta" skills_fingerprint || return 2
    trained_on=$JSON_VALUE
    [ -e "$skills" ] || return 1
    str_field "$skills" weights_sha256 || return 2
    # A model of other skills (the skills were pretrained anew) is trained again.
    [ "$JSON_VALUE" = "$trained_on" ]
}

online_run() {
    local meta="$1/checkpoint/checkpoint.json"
    if [ ! -e "$meta" ]; then
        [ -f "$1/adopted.json" ] && return 0
        return 1
    fi
    int_field "$meta" env_step || return 2
    [ "$JSON_VALUE" -gt "$2" ] && return 0
    CHECK_NOTE="at $JSON_VALUE/$2"
    return 1
}

# The collect stage: never done before it runs.
always_run() { return 1; }

json_string() {
    local s=$1
    s=${s//\\/\\\\}
    s=${s//\"/\\\"}
    s=${s//$'\n'/\\n}
    s=${s//$'\t'/\\t}
    printf '"%s"' "$s"
}

json_int_or_null() { if [ -n "$1" ]; then printf '%s' "$1"; else printf 'null'; fi; }

# write_state STATE [EXIT_CODE [DETAIL]]: $OUT/states/$step.json, atomically; the times are
# STARTED and FINISHED (empty: null), SKIPPED is true or false.
write_state() {
    local dir="$OUT/states" extra=""
    local file="$dir/$step.json" tmp="$dir/.$step.json.partial.$$"
    case "$1" in
        failed) extra=", \"exit_code\": $(json_int_or_null "${2:-}"), \"detail\": $(json_string "${3:-}")" ;;
        interrupted) extra=", \"exit_code\": $2" ;;
    esac
    mkdir -p "$dir" || return 1
    printf '{"format": "mosaud-grid-state/1", "id": %s, "state": "%s"%s, "skipped": %s, "started_unix_s": %s, "finished_unix_s": %s, "slurm_job": %s, "host": %s}\n' \
        "$(json_string "$step")" "$1" "$extra" "${SKIPPED:-false}" \
        "$(json_int_or_null "${STARTED:-}")" "$(json_int_or_null "${FINISHED:-}")" \
        "$(json_string "${SLURM_ARRAY_JOB_ID:-${SLURM_JOB_ID:-}}_${SLURM_ARRAY_TASK_ID:-}")" \
        "$(json_string "${SLURMD_NODENAME:-${HOSTNAME:-}}")" >"$tmp" && mv -f "$tmp" "$file"
}

# The step is done before its task ran anything: keep the times of the run that did it (from
# the last state file, when that says done) and say it was skipped.
write_skipped() {
    local file="$OUT/states/$step.json"
    STARTED="" FINISHED="" SKIPPED=true
    if [ -f "$file" ] && [ "$(json_top "$file" state)" = s:done ]; then
        int_field "$file" started_unix_s && STARTED=$JSON_VALUE
        int_field "$file" finished_unix_s && FINISHED=$JSON_VALUE
    fi
    write_state done
}

forward_signal() {
    SIGNALLED=$1
    if [ -z "$CHILD" ]; then
        # Before the step started: remembered, and the step is not started (see run_step).
        PENDING=$1
        echo "$(date '+%F %T') got SIG$1 before $step started"
        return
    fi
    echo "$(date '+%F %T') got SIG$1: forwarding it to $step (pid $CHILD)"
    kill -s "$1" "$CHILD" 2>/dev/null
}

# Runs the step picked from the table, unless its files say it is done; see the top.
run_step() {
    cd "$WORKDIR" || { echo "cannot enter $WORKDIR" >&2; exit 1; }
    mkdir -p "$OUT/logs" "$OUT/states" || exit 1
    local log="$OUT/logs/$step.log" code rc detail
    # Traps first: a signal during the done check or the start (bash defers it while a
    # foreground command runs, then would carry on) must still stop the task.
    CHILD="" PENDING="" SIGNALLED=""
    trap 'forward_signal INT' INT
    trap 'forward_signal TERM' TERM
    echo "$(date '+%F %T') $STAGE task ${SLURM_ARRAY_TASK_ID:-none}: $step on ${SLURMD_NODENAME:-${HOSTNAME:-?}}"
    CHECK_NOTE="" CHECK_ERROR="" SKIPPED=false STARTED="" FINISHED=""
    "${done_check[@]}"
    rc=$?
    if [ "$rc" -eq 0 ]; then
        echo "skipped: $step is done (${done_check[*]})"
        write_skipped
        exit 0
    elif [ "$rc" -ne 1 ]; then
        echo "FAILED $step: $CHECK_ERROR" >&2
        write_state failed "" "$CHECK_ERROR"
        exit 1
    fi
    STARTED=$(date +%s)
    write_state running || { echo "cannot write $OUT/states/$step.json" >&2; exit 1; }
    echo "started $step (${CHECK_NOTE:+resuming }${CHECK_NOTE:-new}); log: $log"
    printf '==== %s start: %s %s %s\n' "$STARTED" "${step_env[*]}" "$MOSAUD" "${argv[*]}" >>"$log"
    if [ -n "$PENDING" ]; then
        write_state interrupted "$([ "$PENDING" = INT ] && echo 130 || echo 143)"
        echo "stopped $step before it started (SIG$PENDING): submit again to run it"
        [ "$PENDING" = INT ] && exit 130 || exit 143
    fi
    (
        # Default dispositions for the command (a shell may ignore SIGINT in background jobs).
        trap - INT QUIT TERM
        export "${step_env[@]}"
        exec "$MOSAUD" "${argv[@]}"
    ) </dev/null >>"$log" 2>&1 &
    CHILD=$!
    # A signal between the check above and `CHILD=$!` is forwarded now.
    [ -z "$PENDING" ] || kill -s "$PENDING" "$CHILD" 2>/dev/null
    while :; do
        SIGNALLED=""
        wait "$CHILD"
        code=$?
        [ -n "$SIGNALLED" ] || break
        # The signal ended the wait, not the step: wait for the step itself.
        if ! kill -0 "$CHILD" 2>/dev/null; then
            wait "$CHILD"
            rc=$?
            [ "$rc" -ne 127 ] && code=$rc
            break
        fi
    done
    trap - INT TERM
    FINISHED=$(date +%s)
    printf '==== %s exit status: %s\n' "$FINISHED" "$code" >>"$log"
    CHECK_NOTE="" CHECK_ERROR=""
    case "$code" in
        0)
            # The collect stage checks its output (after_check); the steps their done rule.
            if [ -n "${after_check+set}" ]; then "${after_check[@]}"; else "${done_check[@]}"; fi
            rc=$?
            if [ "$rc" -eq 0 ]; then
                write_state done
                echo "done $step"
                exit 0
            elif [ "$rc" -eq 1 ]; then
                detail="exited 0, but its files say ${CHECK_NOTE:-not started} (see done_when in the plan)"
            else
                detail=$CHECK_ERROR
            fi
            write_state failed 0 "$detail"
            ;;
        # `mosaud train` stopped at a checkpoint (130/143), or a command without a handler
        # ended on SIGINT/SIGTERM (128 + signal): the next submission resumes it.
        130 | 143)
            write_state interrupted "$code"
            echo "stopped $step (exit $code): submit again to resume it"
            exit "$code"
            ;;
        *)
            if [ "$code" -gt 128 ]; then
                detail="killed by signal $((code - 128))"
                write_state failed "" "$detail"
            else
                detail="exited $code"
                write_state failed "$code" "$detail"
            fi
            ;;
    esac
    echo "FAILED $step: $detail (log: $log)" >&2
    exit 1
}
