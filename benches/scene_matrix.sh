#!/usr/bin/env bash
# Count Every Rotation on randomized scenes (issue 14's generalisation check): each row is one
# seeded draw of blades (1-5), rotor radius, view angle (0-45 deg), speed (1000-12000 RPM),
# light, background noise and a speed ripple (half the rows: 0.5-2 % at 2-10 Hz), simulated
# by `eventpro sim` (indoor testbed, 0.3 s) and estimated by `eventpro estimate` as a user
# would, with its truth table beside it. Prints the RMAE with and without each rotor's first
# estimate. Usage: benches/scene_matrix.sh [ROWS] [SEED]
# (`just scene-matrix`); EVENTPRO names the binary (default: the release build), and
# ESTIMATE_ARGS adds flags to `eventpro estimate` (e.g. `--min-rim-travel-px 0`, or
# `--truth-at batch_mean` to score each estimate against the truth's mean over its batch
# rather than the truth at its end: on rippled rows the two differ by half a batch's lag).
set -euo pipefail
rows="${1:-12}"
seed="${2:-1}"
bin="${EVENTPRO:-${CARGO_TARGET_DIR:-$HOME/.cache/eventpro-target}/release/eventpro}"
# The indoor testbed's image scale (its default camera and distance): 0.12 m is 197.5 px.
PX_PER_M=1646
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
RANDOM="$seed"
# An integer in [a, b] into `value` (no subshell: a subshell would not advance RANDOM).
draw() { value=$(( $1 + RANDOM % ($2 - $1 + 1) )); }
printf "| row | blades | radius px | view deg | RPM | ripple | lux | noise Hz | estimates | RMAE %% | first %% | RMAE without first %% |\n"
printf "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n"
for ((i = 1; i <= rows; i++)); do
    draw 1 5; blades=$value
    draw 20 200; radius_px=$value
    draw 0 45; view=$value
    draw 1000 12000; rpm=$value
    draw 0 1; lux=$(( value == 0 ? 100 : 1000 ))
    draw 0 20; noise=$value
    # A ripple of 0.5-2 % of the speed at 2-10 Hz on half the rows (an ESC's or a load's).
    draw 0 1; rippled=$value
    draw 5 20; ripple_rpm=$(( rpm * value / 1000 ))
    draw 2 10; ripple_hz=$value
    if (( rippled )); then
        profile="profile: { kind: ripple, amplitude_rpm: $ripple_rpm, freq_hz: $ripple_hz }"
        ripple="${ripple_rpm} @ ${ripple_hz} Hz"
    else
        profile=""
        ripple="-"
    fi
    cat > "$work/s.yaml" <<EOF
scene: indoor_testbed
blades: $blades
radius_m: $(printf "%.4f" "$(echo "$radius_px / $PX_PER_M" | bc -l)")
view_angle_deg: $view
rpm: $rpm
lux: $lux
background_rate_hz: $noise
duration_s: 0.3
$profile
EOF
    "$bin" sim "$work/s.yaml" --seed "$((seed * 1000 + i))" --out "$work/r.raw" > /dev/null
    # shellcheck disable=SC2086 # ESTIMATE_ARGS is a list of flags
    "$bin" estimate "$work/r.raw" --blades "$blades" ${ESTIMATE_ARGS:-} --out "$work/o" > /dev/null 2>&1 || true
    table="$work/o/estimate/default/tables/speed_estimates.csv"
    # The radius the simulator actually drew, from its truth table.
    radius_px=$(awk -F, 'NR == 1 { for (k = 1; k <= NF; k++) if ($k == "radius_px") c = k } NR == 2 { printf "%.0f", $c }' "$work/r.truth.csv")
    # rel_error per estimate, in time order per propeller: all, first, and the rest.
    awk -F, -v row="$i" -v b="$blades" -v r="$radius_px" -v v="$view" -v rpm="$rpm" -v rip="$ripple" -v lux="$lux" -v n="$noise" '
        NR == 1 { for (k = 1; k <= NF; k++) { if ($k == "rel_error") e = k; if ($k == "propeller") p = k }; next }
        $e != "" { all += $e; count++; if (!seen[$p]++) { first += $e; firsts++ } else { rest += $e; rests++ } }
        END {
            if (count == 0) { printf "| %d | %d | %s | %d | %d | %s | %d | %d | 0 | — | — | — |\n", row, b, r, v, rpm, rip, lux, n; exit }
            printf "| %d | %d | %s | %d | %d | %s | %d | %d | %d | %.3f | %.3f | %.3f |\n", row, b, r, v, rpm, rip, lux, n, count,
                100 * all / count, 100 * first / firsts, rests ? 100 * rest / rests : 0
        }' "$table" 2> /dev/null || printf "| %d | %d | %s | %d | %d | %s | %d | %d | 0 | — | — | — |\n" "$i" "$blades" "$radius_px" "$view" "$rpm" "$ripple" "$lux" "$noise"
done
