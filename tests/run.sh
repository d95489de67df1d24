#!/usr/bin/env bash
# The whole test suite: Rust unit, property and integration tests, including
# the interop tests that read our logs with the Python `mcap` package. It
# first installs the pinned PyPI packages of tests/interop/requirements.txt
# and analysis/requirements.txt into .venv-test (once; later runs reuse it).
# Extra arguments go to `cargo test` (e.g. a test name filter).
#
# Two tests need what a plain clone may not have: the real viewer
# (`../shared/viewer/look`, beside the repository) and a real Slurm (root,
# and Debian's slurm and munge packages installed or installable; the test
# provisions the cluster with tests/slurm/setup). `cargo test` skips them
# (`#[ignore]`, listed there as "ignored"); this script then runs each one
# whose needs are met and names the others in its last lines as NOT RUN,
# with what is missing; they are never counted as passed. With
# BEDLOAD_REQUIRE_ALL=1 (CI sets it) a test that cannot run fails the
# script.
set -euo pipefail
cd "$(dirname "$0")/.."
venv=.venv-test
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
fi
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check \
    -r tests/interop/requirements.txt -r analysis/requirements.txt
export BEDLOAD_PYTHON="$PWD/$venv/bin/python"
cargo test --locked "$@"

# The tests that need more than a clone: name, then why not (empty: can run).
viewer_test=suite::viewer::lichtblick_decodes_and_plots_a_json_log_with_the_shipped_layout
slurm_test=suite::slurm::readme_recipe_on_a_real_slurm_survives_scancel_and_suspend
needs_viewer() {
    [ -x ../shared/viewer/look ] || echo "../shared/viewer/look is missing (the headless Lichtblick beside the repository)"
}
needs_slurm() {
    if [ "$(id -u)" != 0 ]; then
        echo "needs root (to install and start slurm and munge)"
    elif ! { command -v slurmctld && command -v munged; } >/dev/null 2>&1 &&
        ! apt-cache show slurmctld munge >/dev/null 2>&1; then
        echo "slurm and munge are not installed and apt has no candidate for them (run apt-get update)"
    fi
}
# A filter given to this script selects among these tests too.
selected() {
    [ $# -le 1 ] && return 0
    local name=$1 arg
    shift
    for arg in "$@"; do
        case "$arg" in -*) ;; *) [[ "$name" == *"$arg"* ]] && return 0 ;; esac
    done
    return 1
}
not_run=()
failed=()
for t in viewer slurm; do
    name="${t}_test"
    name=${!name}
    selected "$name" "$@" || continue
    why=$("needs_$t")
    if [ -n "$why" ]; then
        not_run+=("$name: $why")
    elif ! cargo test --locked --test main -- --ignored --exact "$name"; then
        failed+=("$name")
    fi
done
echo
for f in "${failed[@]}"; do
    echo "FAILED:  $f"
done
for n in "${not_run[@]}"; do
    echo "NOT RUN: $n"
done
if [ ${#failed[@]} -gt 0 ]; then
    exit 1
fi
if [ ${#not_run[@]} -gt 0 ]; then
    if [ "${BEDLOAD_REQUIRE_ALL:-0}" = 1 ]; then
        echo "error: BEDLOAD_REQUIRE_ALL=1 and ${#not_run[@]} test(s) could not run"
        exit 1
    fi
    echo "all other tests passed; the ${#not_run[@]} above did not run (not passed)"
elif [ $# -eq 0 ]; then
    echo "all tests ran and passed"
else
    echo "the selected tests ran and passed"
fi
