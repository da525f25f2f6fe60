"""Measures of the source a reader can repeat (not a test): the longest functions outside
tests, and the files over a line limit. Functions are found by their `fn` line and
measured to the brace that closes their body (strings, chars and comments skipped);
`#[cfg(test)]` modules are left out.

    python3 scripts/py/code_measures.py [--fn-limit 80] [--file-limit 600] [--top 15]

Exit 1 if a function or a file is over its limit.
"""

import argparse
import pathlib
import re
import sys

FN = re.compile(r"^\s*(pub(\([^)]*\))?\s+)?(const\s+)?(unsafe\s+)?fn\s+(\w+)")


def code_only(text):
    """The text with strings, chars and comments blanked (newlines kept)."""
    out, i, n = [], 0, len(text)
    while i < n:
        c = text[i]
        if text.startswith("//", i):
            j = text.find("\n", i)
            j = n if j < 0 else j
            out.append(" " * (j - i))
            i = j
        elif text.startswith("/*", i):
            j = text.find("*/", i + 2)
            j = n if j < 0 else j + 2
            out.append(re.sub(r"[^\n]", " ", text[i:j]))
            i = j
        elif c == "r" and re.match(r'r#*"', text[i:]):
            hashes = re.match(r'r(#*)"', text[i:]).group(1)
            end = '"' + hashes
            j = text.find(end, i + len(hashes) + 2)
            j = n if j < 0 else j + len(end)
            out.append(re.sub(r"[^\n]", " ", text[i:j]))
            i = j
        elif c == '"':
            j = i + 1
            while j < n and text[j] != '"':
                j += 2 if text[j] == "\\" else 1
            out.append(re.sub(r"[^\n]", " ", text[i : j + 1]))
            i = j + 1
        elif c == "'" and re.match(r"'(\\.|[^\\'])'", text[i:]):
            m = re.match(r"'(\\.[^']*|[^\\'])'", text[i:])
            out.append(" " * len(m.group(0)))
            i += len(m.group(0))
        else:
            out.append(c)
            i += 1
    return "".join(out)


def functions(path):
    """(name, first line, length in lines) of each function body outside test modules."""
    lines = code_only(path.read_text()).split("\n")
    skip_until = -1
    found = []
    for k, line in enumerate(lines):
        if k <= skip_until:
            continue
        if line.strip() == "#[cfg(test)]":
            end = close_of(lines, k + 1)
            skip_until = k if end is None else end
            continue
        m = FN.match(line)
        if not m:
            continue
        end = close_of(lines, k)
        if end is not None:
            found.append((m.group(5), k + 1, end - k + 1))
    return found


def close_of(lines, start):
    """The line of the brace that closes the first block opened at or after `start`
    (None: a declaration without a body)."""
    depth, opened = 0, False
    for k in range(start, len(lines)):
        for c in lines[k]:
            if c == "{":
                depth, opened = depth + 1, True
            elif c == "}":
                depth -= 1
                if opened and depth == 0:
                    return k
            elif c == ";" and not opened and depth == 0:
                return None
    return None


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--fn-limit", type=int, default=80)
    ap.add_argument("--file-limit", type=int, default=600)
    ap.add_argument("--top", type=int, default=15)
    ap.add_argument("--root", default=str(pathlib.Path(__file__).resolve().parents[2] / "src"))
    a = ap.parse_args()
    root = pathlib.Path(a.root)
    files = sorted(f for f in root.rglob("*.rs") if f.name != "tests.rs")
    fns = [(n, str(f.relative_to(root.parent)), line, length) for f in files for n, line, length in functions(f)]
    fns.sort(key=lambda t: -t[3])
    print(f"longest functions (of {len(fns)}; limit {a.fn_limit} lines):")
    for n, f, line, length in fns[: a.top]:
        print(f"  {length:4d}  {f}:{line} {n}")
    sizes = sorted(((len(f.read_text().split(chr(10))) - 1, f) for f in files), reverse=True)
    print(f"largest files (of {len(files)}; limit {a.file_limit} lines):")
    for n, f in sizes[:5]:
        print(f"  {n:4d}  {f.relative_to(root.parent)}")
    over = [t for t in fns if t[3] > a.fn_limit] + [s for s in sizes if s[0] > a.file_limit]
    print(f"over the limits: {len(over)}")
    sys.exit(1 if over else 0)


if __name__ == "__main__":
    main()
