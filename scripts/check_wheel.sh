#!/usr/bin/env bash
# The package installs and works without the repository (issue 18, item 4).
#
# Builds the sdist and, from it, the wheel (python -m build), installs the wheel into a fresh
# virtual environment in a temporary folder outside the repository, and there, from a working
# folder outside the repository, runs `formation-dfd --version`, `formation-dfd paper --out X`
# and `formation-dfd run paper`. Every file opened or listed under the repository by those
# commands (and by their worker processes) is recorded by an audit hook and fails the check:
# whatever they read at run time (built-in scenarios and campaigns, data/*.json, the doc pages
# the report quotes) must come from the wheel.
#
# Usage: scripts/check_wheel.sh [PYTHON]     (default python3.11, else python3)
# About 3 min on a 2-core machine when pip's cache holds the dependencies (the paper's chain
# is about a minute of it, the first run of the compiled loop included).
set -euo pipefail
REPO="$(cd "$(dirname "$0")/.." && pwd)"
PY="${1:-${PYTHON:-python3.11}}"
command -v "$PY" >/dev/null 2>&1 || PY=python3
WORK="$(mktemp -d "${TMPDIR:-/tmp}/formation-dfd-wheel.XXXXXX")"
trap 'rm -rf "$WORK"' EXIT
case "$WORK/" in "$REPO"/*) echo "check_wheel: $WORK is inside the repository" >&2; exit 1 ;; esac
start=$SECONDS
step() { echo "check_wheel [$((SECONDS - start)) s]: $*" >&2; }

step "building the sdist and the wheel"
"$PY" -m venv "$WORK/build-env"
"$WORK/build-env/bin/python" -m pip install -q build >"$WORK/pip.log" 2>&1 \
    || { cat "$WORK/pip.log" >&2; exit 1; }
"$WORK/build-env/bin/python" -m build -q --outdir "$WORK/dist" "$REPO" >"$WORK/build.log" 2>&1 \
    || { cat "$WORK/build.log" >&2; exit 1; }
wheel=("$WORK"/dist/*.whl)
sdist=("$WORK"/dist/*.tar.gz)
[ -f "${wheel[0]}" ] && [ -f "${sdist[0]}" ] || { echo "check_wheel: no wheel or sdist" >&2; exit 1; }
step "built $(basename "${sdist[0]}") and $(basename "${wheel[0]}")"
# The licence travels in both (pyproject.toml's license-files): the sdist's top folder and the
# wheel's .dist-info/licenses/. (Listed to files first: `grep -q` on a pipe would cut the
# listing short, a failure under pipefail.)
tar -tzf "${sdist[0]}" >"$WORK/sdist.txt"
"$WORK/build-env/bin/python" -m zipfile -l "${wheel[0]}" >"$WORK/wheel.txt"
grep -qx '[^/]*/LICENSE' "$WORK/sdist.txt" \
    || { echo "check_wheel: no LICENSE in $(basename "${sdist[0]}")" >&2; exit 1; }
grep -q '\.dist-info/licenses/LICENSE ' "$WORK/wheel.txt" \
    || { echo "check_wheel: no LICENSE in $(basename "${wheel[0]}")" >&2; exit 1; }

step "installing the wheel into a fresh environment"
"$PY" -m venv "$WORK/venv"
"$WORK/venv/bin/python" -m pip install -q "${wheel[0]}" >"$WORK/pip.log" 2>&1 \
    || { cat "$WORK/pip.log" >&2; exit 1; }

# An audit hook, loaded by every Python process of the checks (PYTHONPATH's sitecustomize),
# that records each file opened or folder listed under the repository.
mkdir -p "$WORK/guard" "$WORK/run"
cat >"$WORK/guard/sitecustomize.py" <<EOF
import os, sys

_REPO = os.path.realpath("$REPO") + os.sep
_LOG = "$WORK/guard/reads.log"
_EVENTS = {"open", "os.listdir", "os.scandir"}


def _hook(event, args):
    if event not in _EVENTS or not args or isinstance(args[0], int) or args[0] is None:
        return
    path = os.path.realpath(os.fsdecode(args[0]))
    if path.startswith(_REPO):
        with open(_LOG, "a", encoding="utf-8") as log:
            log.write(f"{os.getpid()} {event} {path}\n")


sys.addaudithook(_hook)
EOF
export PYTHONPATH="$WORK/guard"
export PATH="$WORK/venv/bin:$PATH"
cd "$WORK/run"

location="$(python -c 'import formation_dfd; print(formation_dfd.__file__)')"
case "$location" in "$WORK/venv/"*) ;; *)
    echo "check_wheel: formation_dfd imported from $location, not the fresh environment" >&2
    exit 1 ;;
esac
cli_version="$(formation-dfd --version)"
api_version="$(python -c 'import formation_dfd as fd; print(fd.__version__)')"
[ "$cli_version" = "formation-dfd $api_version" ] || {
    echo "check_wheel: '$cli_version' disagrees with fd.__version__ = $api_version" >&2
    exit 1
}
step "$cli_version, imported from $location"

step "formation-dfd paper --out paper"
formation-dfd paper --out paper >paper.log 2>&1 || { cat paper.log >&2; exit 1; }
[ -s paper/report.html ] || { echo "check_wheel: no paper/report.html" >&2; exit 1; }
if grep -q "the docs are not installed" paper/report.html; then
    echo "check_wheel: the report found no doc pages to quote (not in the wheel)" >&2
    exit 1
fi
step "formation-dfd run paper"
formation-dfd run paper >run.json 2>run.log || { cat run.log >&2; exit 1; }
python - run.json <<'EOF'
import json, sys

summary = json.load(open(sys.argv[1], encoding="utf-8"))
assert summary["status"] == "complete", summary["status"]
# The paper's experiment: vehicles 3 and 7 detect the faulty 2 and 6 (README, "Two commands").
found = {k: v["detected_by"] for k, v in summary["detection"]["detections"].items()}
assert found == {"2": 3, "6": 7}, found
EOF

if [ -s "$WORK/guard/reads.log" ]; then
    echo "check_wheel: the installed package read from the repository:" >&2
    sort -u -k2 "$WORK/guard/reads.log" | head -20 >&2
    exit 1
fi
step "ok: the wheel ran the paper's chain and its experiment from $WORK/run, reading nothing" \
    "from the repository ($(find paper -type f | wc -l) files in paper/)"
