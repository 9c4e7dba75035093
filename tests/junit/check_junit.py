"""Reads a `fulcrum test --junit` report with junitparser (an independent JUnit reader) and checks
it against the scene files: one test suite per scene with [[expect]] tables, one test case per
table, the counts consistent, and (unless --allow-failures) every case passed.

    python tests/junit/check_junit.py report.xml scenes/
"""

import argparse
import pathlib
import sys
import tomllib

from junitparser import Error, Failure, JUnitXml, Skipped


def expected_cases(folder):
    """{scene name: number of [[expect]] tables} for the scene files under `folder`."""
    cases = {}
    for path in sorted(pathlib.Path(folder).rglob("*.toml")):
        scene = tomllib.loads(path.read_text())
        if "expect" in scene:
            cases[scene.get("name", path.stem)] = len(scene["expect"])
    return cases


def read(report):
    """{suite name: [(case name, result kind or None, message)]}, and the root's counts."""
    xml = JUnitXml.fromfile(str(report))
    suites = {}
    for suite in xml:
        rows = []
        for case in suite:
            kind, message = None, None
            for r in case.result:
                kind = type(r).__name__
                message = r.message
            rows.append((case.name, kind, message))
        suites[suite.name] = rows
        kinds = [k for _, k, _ in rows]
        # The suite's own attributes agree with its cases.
        assert suite.tests == len(rows), (suite.name, suite.tests, len(rows))
        assert suite.failures == kinds.count(Failure.__name__), suite.name
        assert suite.errors == kinds.count(Error.__name__), suite.name
        assert suite.skipped == kinds.count(Skipped.__name__), suite.name
    return xml, suites


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("report")
    parser.add_argument("scenes")
    parser.add_argument("--allow-failures", action="store_true")
    args = parser.parse_args()
    xml, suites = read(args.report)
    wanted = expected_cases(args.scenes)
    assert set(suites) == set(wanted), (sorted(suites), sorted(wanted))
    for name, count in wanted.items():
        assert len(suites[name]) == count, (name, len(suites[name]), count)
    total = sum(wanted.values())
    bad = [(s, c, k, m) for s, rows in suites.items() for c, k, m in rows if k]
    if bad and not args.allow_failures:
        for b in bad:
            print("not passed:", *b, file=sys.stderr)
        sys.exit(1)
    print(f"junitparser read {args.report}: {len(suites)} suites, {total} cases, "
          f"{len(bad)} not passed")


if __name__ == "__main__":
    main()
