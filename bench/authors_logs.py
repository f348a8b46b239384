"""Import the paper A authors' own logged domino scoops into a run directory (not a test, not shipped data).

    python bench/authors_logs.py [--repo GITDIR] [-o runs/authors-scoops]

The logs are ``media/plot_light/data.json`` and ``media/plot_dark/data.json`` of the public repository
JS-RML/high_speed_scooping at commits 673301a, 21c0f80, 8d4838b, bb5c4e2 and 930ed59 (2022-01-25 .. 01-28): ten
files, eight distinct scoops (at bb5c4e2 and 930ed59 the light and dark files have the same bytes, and the importer
keeps one trial each). The repository has no licence, so its files are not copied into scooplab: this script reads
them from a clone (``git clone https://github.com/JS-RML/high_speed_scooping``; GITDIR may be bare) with ``git
show COMMIT:PATH`` and runs ``scooplab import ddh-logger`` on them, each labelled
``JS-RML/high_speed_scooping@COMMIT:PATH`` and declared as what the authors' plots show: a domino scoop
(``object=domino_block``, ``method=scoop``). No outcome is declared: the logs do not say whether the domino
was held (``unlabelled``).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = "JS-RML/high_speed_scooping"
COMMITS = ("673301a", "21c0f80", "8d4838b", "bb5c4e2", "930ed59")
FILES = ("media/plot_light/data.json", "media/plot_dark/data.json")
DEFAULT_CLONE = Path("/work/.mirror/JS-RML+high_speed_scooping/repo")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repo", type=Path, default=DEFAULT_CLONE, help="a clone of JS-RML/high_speed_scooping")
    ap.add_argument("-o", "--out", type=Path, default=Path("runs/authors-scoops"))
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        sources, labels = [], []
        for commit in COMMITS:
            for path in FILES:
                data = subprocess.run(["git", "-C", str(args.repo), "show", f"{commit}:{path}"], capture_output=True,
                                      check=False)
                if data.returncode:
                    print(f"Error: {args.repo}: no {commit}:{path} ({data.stderr.decode().strip()})", file=sys.stderr)
                    return 2
                out = Path(tmp) / f"{commit}_{Path(path).parent.name}.json"
                out.write_bytes(data.stdout)
                sources.append(str(out))
                labels += ["--source", f"{REPO}@{commit}:{path}"]
        cmd = [sys.executable, "-m", "scooplab", "import", "ddh-logger", *sources, "-o", str(args.out),
               "--set", "object=domino_block", "--set", "method=scoop", *labels]
        return subprocess.run(cmd, check=False).returncode


if __name__ == "__main__":
    raise SystemExit(main())
