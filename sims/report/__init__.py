"""Reports of benchmark results: `write_report(RESULTS)` (or `coorgrasp report RESULTS`).

    stats     per-group SR and metrics from the results store's rows
    tables    Table II, Table V, errors, throughput (markdown)
    findings  bootstrap 95 % intervals; the paper's findings checked
    charts    Fig. 8, tactile noise, wall time (PNG)
    authors   the authors' per_episode.csv matched to our episodes
    writer    write_report: report.md, report.csv, report.json and the PNGs
"""

from coorgrasp_drake.sims.report.authors import default_reference, load_reference
from coorgrasp_drake.sims.report.writer import write_report

__all__ = ["default_reference", "load_reference", "write_report"]
