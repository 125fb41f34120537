"""Section: the assignment's part (i) claims in full: registrations and every reading's numbers (:mod:`filter_zoo.comparisons.judging.claims`)."""

from __future__ import annotations

import pandas as pd

from filter_zoo.comparisons.judging.findings import by_topic
from filter_zoo.comparisons.measures.cost_split import PARTS, load_cost_split
from filter_zoo.reports.claim_wording import claim_becomes, question, registration, verdict_line
from filter_zoo.reports.formatting import table_from_frame
from filter_zoo.reports.page import Block, Cell, Column, Paragraph, Row, Section, Table
from filter_zoo.reports.report_data import ReportData

ID = "part-i"
TITLE = "Part (i), measured"
#: Place on the page (sections are sorted by it).
ORDER = 80
#: The section's opening paragraph.
INTRO = (
    "The assignment's part (i) argues that Kalman filters are cheaper, at least as accurate, that truncating the "
    "Gaussian avoids the particle filter's problems near obstacles, that a particle filter can exploit non-Gaussian "
    "noise, and that a uniform prior hurts Kalman filters (tested against a single EKF and against a Gaussian sum of "
    "EKFs). Each claim was registered in code before any data: the "
    "estimator pair, the scenario, the metric, the test and its margin, and the runs its power needs. Estimate, "
    "interval and p-value of each come from one statistic: the Hodges-Lehmann estimate of the per-run log ratio "
    "with its exact signed-rank interval, or for success flags the exact unconditional interval of the difference "
    "of rates; the verdict is read off the interval at the stated level, so it can never disagree with it. The "
    "non-Gaussian claim is an interaction: heavy-tailed and gaussian-twin share every run's trajectory and differ "
    "only in the shape of the range noise (equal variance), so only what the noise's shape does is tested. The cost "
    "claim holds only if equal accuracy holds too, on runs that did not choose the particle count."
)


def registration_table(context: ReportData) -> Table:
    """Every registered reading: its pair, scenario, metric, test, margin and planned runs, then its verdict."""
    columns = [
        Column("claim", "text"),
        Column("reading", "text"),
        Column("registration", "text"),
        Column("verdict", "text"),
    ]
    rows = [
        Row(
            [
                Cell(finding.topic, None, "text", "claim"),
                Cell(finding.reading.reading, None, "text", "reading"),
                Cell(registration(finding), None, "text", "registration"),
                Cell(finding.verdict, None, "text", "verdict"),
            ],
            finding.key,
        )
        for finding in context.findings
    ]
    return Table("claim-registrations", columns, rows)


def build(context: ReportData) -> Section:
    """The section: the registrations, then every reading with its full numbers."""
    section = Section(ID, TITLE, [Paragraph(INTRO)])
    section.blocks.append(Block("Registered before the data", tables=[registration_table(context)]))
    findings = Block("Every reading")
    for topic, found in by_topic(context.findings).items():
        for finding in found:
            css = {"contradicts": "contradiction"}.get(finding.verdict, "")
            findings.paragraphs.append(Paragraph(f"{question(finding.topic)}. {verdict_line(finding)}", css))
        becomes = claim_becomes(topic, found)
        if becomes:
            findings.paragraphs.append(Paragraph(becomes))
    section.blocks.append(findings)
    section.blocks.append(cost_split_block(context))
    return section


def cost_split_block(context: ReportData) -> Block:
    """Each Gaussian filter's step split into filterpy's algebra, process noise, measurement model and safety layer."""
    stored = load_cost_split(context.store.path)
    block = Block("Where a Gaussian filter's step goes")
    if stored is None:
        block.paragraphs.append(
            Paragraph("Not measured for this results directory (`filter-zoo report` measures it with its sweep).")
        )
        return block
    rows = [
        {
            "filter": row["filter"],
            "step CPU (us)": row.get("step_cpu_us"),
            **{f"{part.replace('_', ' ')} (us)": row.get(f"{part}_cpu_us") for part in PARTS},
            "safety share": row.get("safety_share_cpu"),
        }
        for row in stored["rows"]
    ]
    frame = pd.DataFrame(rows)
    block.tables.append(table_from_frame("cost-split", frame, key="filter", text_columns=("filter",)))
    machine = stored.get("machine", {})
    block.paragraphs.append(
        Paragraph(
            f"Median CPU time per predict + update over {stored.get('steps', '?')} steps of one tracking run "
            "(the gaussian_split case of filter-zoo bench): filterpy is its predict and update, process "
            "noise is F and Q = G M G^T, measurement is the ray casting outside filterpy, and the safety layer is "
            "the rest (argument checks, beam selection, gating, belief checks and truncation). This "
            f"implementation on {machine.get('cpu', 'this machine')} (load average "
            f"{machine.get('load_average_1min', '?')}): the algorithm is filterpy plus the model; the safety layer is "
            "this toolkit's overhead."
        )
    )
    return block
