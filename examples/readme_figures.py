"""The README's output blocks, produced by running the commands they show.

Each block in README.md that follows a line ``<!-- readme_figures: NAME -->`` is the standard output
of the command NAME below, run in a scratch folder from the repository root. Timings (a number
followed by `` s``) differ from run to run; everything else must be what the command prints.

    python examples/readme_figures.py            # print each block as the commands print it now
    python examples/readme_figures.py --write    # rewrite the README's blocks with it python
    examples/readme_figures.py --check    # exit 1, naming the block, where the README differs
"""

from __future__ import annotations

import re
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
TALOS = ROOT / "examples" / "data" / "talos"
COMMANDS = {
    "demo": ["demo", "--out", "demo", "--no-png"],
    "select-poses": [
        "select-poses",
        "ur10",
        "--tool",
        "tool0",
        "--choose",
        "15",
        "--measure",
        "position",
        "--known-base",
        "--known-marker",
        "-o",
        "poses.csv",
        "--report",
        "plan.json",
    ],
    "cross-validate": [
        "cross-validate",
        str(TALOS / "talos_full_v2.urdf"),
        str(TALOS / "talos_left_arm_02_10_contact.csv"),
        "--tool",
        "gripper_left_base_link",
        "--folds",
        "5",
        "--repeats",
        "2",
    ],
}
MARK = re.compile(r"<!-- readme_figures: ([\w-]+) -->\n```\n(.*?)```", re.S)
SECONDS = re.compile(r"\d+(\.\d+)? s\b")


def output_of(name: str) -> str:
    """What ``modcal`` prints for block ``name``, run in a scratch folder."""
    with tempfile.TemporaryDirectory() as scratch:
        done = subprocess.run(
            [sys.executable, "-m", "modcal_pin.cli", *COMMANDS[name]],
            cwd=scratch,
            capture_output=True,
            text=True,
            timeout=600,
        )
    if done.returncode != 0:
        raise RuntimeError(f"{name}: exit {done.returncode}: {done.stderr.strip()}")
    return done.stdout


def normalised(text: str) -> str:
    """``text`` with its timings blanked (they change from run to run)."""
    return SECONDS.sub("<t> s", text)


def blocks(text: str) -> dict[str, str]:
    """The README's marked blocks: name -> content."""
    return {m.group(1): m.group(2) for m in MARK.finditer(text)}


def main(argv: list[str]) -> int:
    text = README.read_text()
    found = blocks(text)
    unknown = set(found) - set(COMMANDS)
    if unknown:
        print(f"README names blocks with no command: {sorted(unknown)}", file=sys.stderr)
        return 1
    outputs = {name: output_of(name) for name in found}
    if "--check" in argv:
        stale = [name for name in found if normalised(found[name]) != normalised(outputs[name])]
        for name in stale:
            print(
                f"README block {name!r} is not what the command prints now:\n{outputs[name]}",
                file=sys.stderr,
            )
        return 1 if stale else 0
    if "--write" in argv:
        README.write_text(
            MARK.sub(
                lambda m: f"<!-- readme_figures: {m.group(1)} -->\n```\n{outputs[m.group(1)]}```",
                text,
            )
        )
        return 0
    for name, out in outputs.items():
        print(f"--- {name}\n{out}", end="")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
