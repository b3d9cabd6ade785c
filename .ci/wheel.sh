#!/usr/bin/env bash
# Build the wheel and install it into a clean venv (no editable checkout on its path), then
# check that the installed package finds its own data: shipped configs, templates, the
# plugin's sources. Usage: .ci/wheel.sh [PYTHON]   (make wheel)
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${1:-python3}
OUT=build/wheel
rm -rf "$OUT" && mkdir -p "$OUT"
"$PY" -m pip wheel --quiet --no-deps --wheel-dir "$OUT/dist" .
"$PY" -m venv "$OUT/venv"
"$OUT/venv/bin/python" -m pip install --quiet "$OUT"/dist/lmpflow-*.whl
cd "$OUT"   # away from the checkout, so `import lmpflow` can only find the installed wheel
venv/bin/python - <<'PY'
import pathlib, subprocess, sys
import lmpflow
from lmpflow.simulate import plugin
root = pathlib.Path(lmpflow.__file__).parent
assert "site-packages" in str(root), f"lmpflow imported from {root}, not the wheel"
repo = pathlib.Path("../..").resolve()
tracked = subprocess.run(["git", "-C", str(repo), "ls-files", "lmpflow", "inputs"],
                         capture_output=True, text=True, check=True).stdout.split()
missing = []
for f in tracked:
    if f.endswith((".py", ".pyc")) and "__pycache__" in f:
        continue
    dest = root / f[len("lmpflow/"):] if f.startswith("lmpflow/") else root / f
    if not dest.exists():
        missing.append(f)
if missing:
    sys.exit("the wheel lacks tracked files: " + ", ".join(missing))
print(f"wheel {lmpflow.__version__}: {len(tracked)} tracked package files all installed")
PY
venv/bin/lmpflow --help >/dev/null
venv/bin/lmpflow render default -o deck.lmp >/dev/null
test -s deck.lmp || { echo "render from the wheel wrote no deck"; exit 1; }
echo "wheel: installed in a clean venv, lmpflow --help and render work"
