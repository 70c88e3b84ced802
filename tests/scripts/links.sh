#!/usr/bin/env bash
# Every link in the project's Markdown points inside the repository, at a file that exists.
set -euo pipefail
cd "$(dirname "$0")/../.."
python3 - <<'PY'
import pathlib, re, sys
bad = []
files = [pathlib.Path(p) for p in ["README.md", "BENCHMARKS.md", "mlcur-core/README.md", "mlcur-train/README.md"]]
files += sorted(pathlib.Path("docs").glob("*.md"))
for f in files:
    text = re.sub(r"```.*?```", "", f.read_text(), flags=re.S)
    for target in re.findall(r"\]\(([^)\s]+)\)", text):
        if re.match(r"[a-z]+://|mailto:", target):
            bad.append(f"{f}: {target} points outside the repository")
            continue
        path = (f.parent / target.split("#")[0]).resolve()
        if target.split("#")[0] and not path.exists():
            bad.append(f"{f}: {target} does not exist")
if bad:
    print("\n".join(bad)); sys.exit(1)
print(f"links: {len(files)} files, every link inside the repository and present")
PY
