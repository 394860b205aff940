"""Keeps the docs true: every relative link in the Markdown pages resolves (files, and headings
for `#anchors`), every `trainer`, `vehicle-sim` and `autopilot` subcommand and flag shown in a
code block exists in that binary's `--help`, and every policy file named exists.

    python tests/scripts/check_docs.py --bin-dir ~/.cache/learning-to-fly/target/release

Exits 1 listing every problem found, 0 when there are none.
"""

import argparse
import re
import shlex
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
PAGES = ["README.md", "ARCHITECTURE.md", "policies/README.md", "docs/*.md"]
BINARIES = ("trainer", "vehicle-sim", "autopilot")
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")
FENCE = re.compile(r"^```")
POLICY_PATH = re.compile(r"\bpolicies/[\w.-]+\.(?:json|toml|png)\b")


def pages():
    found = []
    for pattern in PAGES:
        found.extend(sorted(REPO.glob(pattern)))
    return found


def slug(heading):
    """GitHub's anchor for a heading: lower case, punctuation dropped, spaces as hyphens."""
    text = re.sub(r"[`*_]", "", heading.strip().lower())
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def anchors(path):
    found = set()
    in_code = False
    for line in path.read_text().splitlines():
        if FENCE.match(line):
            in_code = not in_code
        elif not in_code and line.startswith("#"):
            found.add(slug(line.lstrip("#")))
    return found


def check_links(page, text, problems):
    prose = re.sub(r"```.*?```", "", text, flags=re.S)
    for target in LINK.findall(prose):
        if re.match(r"[a-z]+:", target):
            continue
        file_part, _, anchor = target.partition("#")
        path = (page.parent / file_part).resolve() if file_part else page
        where = f"{page.relative_to(REPO)}: link {target}"
        if not path.exists():
            problems.append(f"{where}: no such file")
        elif anchor and path.suffix == ".md" and anchor not in anchors(path):
            problems.append(f"{where}: no heading #{anchor} in {path.relative_to(REPO)}")


def code_blocks(text):
    """The lines of each shell code block (untagged or `sh`; `text`, `python`, `json` and the
    like are not commands)."""
    block, inside, shell = [], False, False
    for line in text.splitlines():
        if FENCE.match(line):
            if inside and shell:
                yield block
            language = line[3:].strip()
            block, inside, shell = [], not inside, language in ("", "sh", "bash", "console")
        elif inside:
            block.append(line)


def invocations(block):
    """(binary, arguments) for each command line of a code block that runs one of ours."""
    aliases = {}
    for line in block:
        command = line.split(" #")[0].strip()
        if not command or command.startswith(("#", "INFO", "{")):
            continue
        try:
            words = shlex.split(command, comments=True)
        except ValueError:
            continue
        for name, value in (w.split("=", 1) for w in words if re.match(r"^[A-Z]\w*=", w)):
            base = Path(value).name
            if base in BINARIES:
                aliases[f"${name}"] = base
        for i, word in enumerate(words):
            if i > 0 and words[i - 1] in ("-p", "--package", "--bin"):
                break  # cargo naming the package, not running it
            base = aliases.get(word) or Path(word.replace("$B/", "")).name
            if base in BINARIES and (word.startswith(("$", "~", "/")) or word == base):
                rest = []
                for arg in words[i + 1 :]:
                    if arg in ("&", "&&", "|", ";"):
                        break
                    rest.append(arg)
                yield base, rest
                break


def help_text(bin_dir, binary, subcommands, cache):
    key = (binary, tuple(subcommands))
    if key not in cache:
        out = subprocess.run(
            [str(bin_dir / binary), *subcommands, "--help"],
            capture_output=True,
            text=True,
            check=False,
        )
        cache[key] = out.stdout if out.returncode == 0 else None
    return cache[key]


def subcommands_of(help_out):
    names, inside = set(), False
    for line in help_out.splitlines():
        if line.startswith("Commands:"):
            inside = True
        elif inside and line.strip() and line.startswith("  "):
            names.add(line.split()[0])
        elif inside and not line.startswith(" "):
            inside = False
    return names


def check_invocation(page, binary, args, bin_dir, cache, problems):
    where = f"{page.relative_to(REPO)}: `{binary} {' '.join(args)}`"
    path = []
    top = help_text(bin_dir, binary, [], cache)
    if top is None:
        problems.append(f"{where}: {binary} --help failed")
        return
    known = subcommands_of(top)
    flags_with_values = {"--config"}
    # Subcommands (and `train`'s algorithm) come first, after global flags and their values.
    i = 0
    while known and i < len(args):
        arg = args[i]
        if arg in flags_with_values:
            i += 2
            continue
        if arg.startswith("-"):
            i += 1
            continue
        if arg not in known:
            if not path:
                problems.append(f"{where}: no subcommand {arg!r}")
            break
        path.append(arg)
        sub = help_text(bin_dir, binary, path, cache)
        known = subcommands_of(sub) if sub else set()
        i += 1
    helped = help_text(bin_dir, binary, path, cache) or ""
    for arg in args:
        if arg.startswith("--"):
            flag = arg.split("=", 1)[0]
            if not re.search(rf"(^|[\s,]){re.escape(flag)}\b", helped, re.M):
                problems.append(f"{where}: {' '.join([binary, *path])} has no {flag}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bin-dir", type=Path, required=True)
    options = parser.parse_args()
    problems, cache = [], {}
    for page in pages():
        text = page.read_text()
        check_links(page, text, problems)
        for name in sorted(set(POLICY_PATH.findall(text))):
            if not (REPO / name).exists():
                problems.append(f"{page.relative_to(REPO)}: {name} does not exist")
        for block in code_blocks(text):
            for binary, args in invocations(block):
                check_invocation(page, binary, args, options.bin_dir, cache, problems)
    for problem in problems:
        print(problem)
    checked = len(pages())
    print(f"check_docs: {checked} pages, {len(problems)} problems")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
