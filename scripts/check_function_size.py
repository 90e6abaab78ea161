#!/usr/bin/env python3
"""Fails when a function in src/ or apps/ is longer than --max lines (default 150).

    /usr/bin/python3 scripts/check_function_size.py [--max N] [--list] [PATH...]

A short brace-matching scan of C++ (comments, string and character literals
removed first), not a compiler: a function is a brace block at namespace or
class level whose header ends in a parameter list (with optional qualifiers,
a trailing return type or a constructor's initialiser list). Its length runs
from the first line of its signature to its closing brace, so lambdas and
local classes count toward the function that holds them. --list prints every
function of at least --max/2 lines, longest first. Standard library only.
"""
import argparse
import os
import re
import sys

SCOPE = re.compile(r"\b(namespace|class|struct|union|enum)\b[^()]*$")
FUNC_END = re.compile(r"\)\s*(const|override|final|noexcept|mutable|&|&&|\s)*(->[^{;]*)?$")
INIT_LIST = re.compile(r"\)\s*(noexcept\s*)?:\s*[\w:]+\s*[({]")


def strip(src):
    """Blanks comments and literals, keeping newlines (line numbers stay)."""
    out, i, n = [], 0, len(src)
    raw = re.compile(r'R"([^(\s]*)\(')
    while i < n:
        c = src[i]
        if src.startswith("//", i):
            j = src.find("\n", i)
            j = n if j < 0 else j
            out.append(" " * (j - i)); i = j
        elif src.startswith("/*", i):
            j = src.find("*/", i + 2)
            j = n if j < 0 else j + 2
            out.append(re.sub(r"[^\n]", " ", src[i:j])); i = j
        elif c == "R" and raw.match(src, i):
            m = raw.match(src, i)
            end = src.find(")" + m.group(1) + '"', m.end())
            j = n if end < 0 else end + len(m.group(1)) + 2
            out.append(re.sub(r"[^\n]", " ", src[i:j])); i = j
        elif c in "\"'":
            if c == "'" and i > 0 and (src[i - 1].isalnum()) and src[i - 1] != "u":  # digit separator 1'000
                out.append(" "); i += 1; continue
            j = i + 1
            while j < n and src[j] != c:
                j += 2 if src[j] == "\\" else 1
            j = min(j + 1, n)
            out.append(re.sub(r"[^\n]", " ", src[i:j])); i = j
        else:
            out.append(c); i += 1
    return "".join(out)


def functions(path):
    text = strip(open(path, encoding="utf-8", errors="replace").read())
    text = re.sub(r"^\s*#.*$", "", text, flags=re.M)  # preprocessor lines
    stack = []  # (kind, start_line, name)
    header_start = 0
    found = []
    line = 1
    for i, c in enumerate(text):
        if c == "\n":
            line += 1
        elif c in ";}" or c == "{":
            if c == "{":
                header = text[header_start:i]
                in_func = any(k == "func" for k, _, _ in stack)
                h = " ".join(header.split())
                if in_func:
                    kind = "inner"
                elif SCOPE.search(h) or h.startswith("extern"):
                    kind = "scope"
                elif FUNC_END.search(h) or INIT_LIST.search(h):
                    kind = "func"
                else:
                    kind = "inner"
                k = len(header) - len(header.lstrip())
                first = line - header[k:].count("\n")  # the signature's first line
                name = ""
                if kind == "func":
                    m = re.search(r"([~\w:]+(?:operator\S*)?)\s*\(", h)
                    name = m.group(1) if m else h[:40]
                stack.append((kind, first, name))
            elif c == "}" and stack:
                kind, first, name = stack.pop()
                if kind == "func":
                    found.append((line - first + 1, path, first, name))
            header_start = i + 1
    return found


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--max", type=int, default=150)
    ap.add_argument("--list", action="store_true")
    ap.add_argument("paths", nargs="*", default=["src", "apps"])
    a = ap.parse_args()
    root = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
    os.chdir(root)
    found = []
    for p in a.paths:
        for d, _, files in os.walk(p):
            for f in sorted(files):
                if f.endswith((".cpp", ".h", ".hpp", ".cc")):
                    found += functions(os.path.join(d, f))
    found.sort(reverse=True)
    if a.list:
        for n, path, first, name in found:
            if n >= a.max // 2:
                print(f"{n:5d}  {path}:{first}  {name}")
    long = [f for f in found if f[0] > a.max]
    for n, path, first, name in long:
        print(f"check_function_size: {path}:{first}: {name} is {n} lines (at most {a.max})")
    if long:
        print(f"check_function_size: FAIL: {len(long)} function(s) longer than {a.max} lines")
        return 1
    print(f"check_function_size: OK: {len(found)} functions, the longest {found[0][0] if found else 0} lines (at most {a.max})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
