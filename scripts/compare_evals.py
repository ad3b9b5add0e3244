#!/usr/bin/env python3
"""Before/after tables from two `sgnn eval` summaries (summary.md) of the same scenes.

    scripts/compare_evals.py OLD/summary.md NEW/summary.md [--old-name v1] [--new-name v2]
                             [--methods 'sgnn blended blended-gap:4'] > compare.md

For each section of the summaries (synthetic scenes, real scenes) and each table in it, prints
the rows of the chosen methods (separated by spaces: a rule may hold `,` and `|`) of both summaries, each labelled with its summary's name, plus the
baselines that do not depend on the model (input, target, poisson) once, from the new summary.
Cells are copied as printed by `sgnn eval`; a column whose header differs between the two
summaries is an error (the evaluations would not be comparable).
"""
import argparse
import re
import sys

BASELINES = ("input", "target", "poisson")


def cells_of(row):
    """The cells of a Markdown table row; `\\|` inside a cell (a rule such as gap:4|reach:0.25)
    is not a separator."""
    return [c.strip().replace("\\|", "|") for c in re.split(r"(?<!\\)\|", row.strip().strip("|"))]


def parse(path):
    """{section: [(title, header, {method: cells})]} from a summary.md."""
    sections, section, title = {}, None, None
    lines = open(path, encoding="utf-8").read().splitlines()
    i = 0
    while i < len(lines):
        line = lines[i]
        if line.startswith("### "):
            section = line[4:].split("(")[0].strip()
            sections[section] = []
        elif line.startswith("|") and section is not None:
            header = cells_of(line)
            rows = {}
            i += 2  # the header's separator row
            while i < len(lines) and lines[i].startswith("|"):
                cells = cells_of(lines[i])
                rows[cells[0]] = cells[1:]
                i += 1
            sections[section].append((title, header, rows))
            continue
        elif line.strip() and section is not None:
            title = line.strip()
        i += 1
    return sections


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old")
    ap.add_argument("new")
    ap.add_argument("--old-name", default="old")
    ap.add_argument("--new-name", default="new")
    ap.add_argument("--methods", default="sgnn blended blended-gap:4")
    args = ap.parse_args()
    old, new = parse(args.old), parse(args.new)
    methods = args.methods.split()
    for section, tables in new.items():
        if section not in old:
            print(f"(section '{section}' only in {args.new}: skipped)", file=sys.stderr)
            continue
        old_tables = {title: (header, rows) for title, header, rows in old[section]}
        print(f"### {section}\n")
        for title, header, rows in tables:
            if title not in old_tables:
                print(f"(table '{title[:40]}…' only in {args.new}: skipped)", file=sys.stderr)
                continue
            old_header, old_rows = old_tables[title]
            if old_header != header:
                sys.exit(f"compare_evals.py: the columns of '{title[:60]}…' differ: {old_header} vs {header}")
            print(f"{title}\n")
            print("| " + " | ".join(header) + " |")
            print("|" + "---|" * len(header))
            for m in BASELINES:
                if m in rows:
                    print(f"| {m} | " + " | ".join(rows[m]) + " |")
            for m in methods:
                for name, source in ((args.old_name, old_rows), (args.new_name, rows)):
                    if m in source:
                        print(f"| {m} ({name}) | " + " | ".join(source[m]) + " |")
            print()


if __name__ == "__main__":
    main()
