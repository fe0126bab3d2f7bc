"""Read whatever results exist into plain data (:mod:`dpmval.report.model`).

The first step of the report (load → checks → rendering): the producers' tables and
time series under a results root, joined with the paper's tables, the oblique suite's
output, the reference bed run the package ships and the quick bed measured against it.
Nothing here raises on missing or malformed results: a loader returns empty data and
records why in ``problems``, so the report can say so; nothing here decides pass or fail.
One module per section (collisions, bed, reference, quick_bed, ergun, bench, oblique),
the paper's tables (paper) and what they share (common); :func:`load_all` joins them.
"""

from __future__ import annotations

import logging
from pathlib import Path

from dpmval.manifest import CorruptData
from dpmval.report import paths
from dpmval.report.load.bed import bed_comparison, load_bed
from dpmval.report.load.bench import load_bench
from dpmval.report.load.collisions import load_collisions
from dpmval.report.load.ergun import load_ergun
from dpmval.report.load.oblique import load_oblique
from dpmval.report.load.paper import load_paper
from dpmval.report.load.quick_bed import load_quick_bed
from dpmval.report.load.reference import load_codes, load_protocol, load_references
from dpmval.report.model import Results, SectionData
from dpmval.scenes.bed.outputs import TABLE4, TABLE5

log = logging.getLogger(__name__)


def load_all(results: Path) -> Results:
    """Every section under ``results``, the oblique suite, the reference and quick bed.

    A section whose loader raises is kept, empty, with the error among its problems.
    """
    layout = paths.Layout(results)
    problems: list[str] = []
    paper = load_paper()
    secs: dict[str, SectionData] = {}
    for name, loader in (("collisions", lambda: load_collisions(layout, paper)),
                         ("bed", lambda: load_bed(layout)),
                         ("ergun", lambda: load_ergun(layout)),
                         ("bench", lambda: load_bench(layout))):
        try:
            secs[name] = loader()
        except Exception as exc:  # noqa: BLE001 - a broken section must not break the rest
            log.exception("loading %s results failed", name)
            s = SectionData(name, paths.SECTIONS[name].command)
            s.problems.append(f"could not load the results: {type(exc).__name__}: {exc}")
            secs[name] = s
    try:
        references: dict | None = load_references()
    except CorruptData:  # a damaged shipped state: refused, nothing rendered
        raise
    except Exception as exc:  # noqa: BLE001 - a broken state must not break the report
        log.exception("loading the reference bed runs failed")
        problems.append(f"reference bed runs: {type(exc).__name__}: {exc}")
        references = None
    reference = (references or {}).get("runs", {}).get(2.0)
    if references is not None:
        try:   # refdem's 2.0 Umf bed in the results, against the reference run
            references["codes"] = load_codes(layout.dir("bed"), references)
        except CorruptData:
            raise
        except Exception as exc:  # noqa: BLE001 - the check then says it could not load
            log.exception("loading the refdem bed run failed")
            references["codes"] = {"error": f"{type(exc).__name__}: {exc}"}
        try:   # refdem's saved runs at the paper's protocol (20 s, the last 5 s)
            references["protocol"] = load_protocol(references)
        except CorruptData:
            raise
        except Exception as exc:  # noqa: BLE001 - the table then says it could not load
            log.exception("loading refdem's protocol runs failed")
            references["protocol"] = {"error": f"{type(exc).__name__}: {exc}"}
    try:
        quick = load_quick_bed(results)
    except CorruptData:
        raise
    except Exception as exc:  # noqa: BLE001 - the checks then say it raised
        log.exception("quick bed checks failed")
        quick = {"error": exc}
    # the Table 4/5 analogues' rows: the paper's sources and this run, per velocity
    secs["bed"].extra["comparison"] = {
        "rows4": bed_comparison(secs["bed"], paper, "table4", TABLE4),
        "rows5": bed_comparison(secs["bed"], paper, "table5", TABLE5)}
    oblique = load_oblique(results, secs["collisions"])
    return Results(root=results, paper=paper, sections=secs, oblique=oblique,
                   reference=reference, quick_bed=quick, problems=problems,
                   references=references)
