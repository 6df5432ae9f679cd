#!/usr/bin/env bash
# Refresh constraints.txt on purpose: install the newest releases the project's own ranges allow
# into a scratch venv, run the README's checks (ruff, mypy, pytest) with them, and rewrite
# constraints.txt only when all three pass. Run from anywhere; the Debian packages of README
# command 2 must already be installed. Review `git diff constraints.txt` before committing.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

scratch="$(mktemp -d)"
trap 'rm -rf "$scratch"' EXIT
python3 -m venv "$scratch/venv"
"$scratch/venv/bin/pip" install -e '.[test,model,distributed]'
"$scratch/venv/bin/ruff" check .
"$scratch/venv/bin/mypy"
"$scratch/venv/bin/pytest"

header="$(sed -n '/^#/p;/^[^#]/q' constraints.txt)"
{
    printf '%s\n' "$header"
    "$scratch/venv/bin/pip" freeze --all --exclude-editable | grep -v '^pip=='
} > constraints.txt.new
mv constraints.txt.new constraints.txt
echo "constraints.txt refreshed ($(grep -c '==' constraints.txt) pins); review with: git diff constraints.txt"
