"""The JUnit XML report of a session: one testsuite per controller, one testcase per expectation (what
CI systems read)."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from app.sessions.runner import SessionReport


def junit_tree(report: SessionReport) -> ET.ElementTree:
    """JUnit XML: one testsuite per controller, one testcase per expectation."""
    root = ET.Element("testsuites", name=report.session.name, tests=str(len(report.outcomes)),
                      failures=str(len(report.failures())))  # fmt: skip
    for r in report.runs:
        suite = ET.SubElement(root, "testsuite", name=f"{report.session.name}[{r.controller}]",
                              tests=str(len(r.outcomes)),
                              failures=str(sum(not o.passed for o in r.outcomes)),
                              errors="0", time=f"{r.wall_s:.3f}")  # fmt: skip
        props = ET.SubElement(suite, "properties")
        for k, v in (("scenario", report.session.scenario_name), ("controller", r.controller),
                     ("seed", report.session.seed), ("where", report.where),
                     ("run_id", r.run_id or "")):  # fmt: skip
            ET.SubElement(props, "property", name=k, value=str(v))
        for o in r.outcomes:
            case = ET.SubElement(suite, "testcase", classname=f"{report.session.name}.{r.controller}",
                                 name=o.expectation.label())  # fmt: skip
            if not o.passed:
                ET.SubElement(case, "failure", message=o.message, type=o.expectation.kind).text = o.line()
            ET.SubElement(case, "system-out").text = o.line()
    ET.indent(root)
    return ET.ElementTree(root)
