"""The report's tables: every table is a :class:`~dpmval.report.tables.cells.Table` of
cells the template draws alike.

Rendering only: each builder receives loaded data (:mod:`dpmval.report.load`) and turns
it into rows; a cell outside its check's tolerance is coloured with the tolerance from
:mod:`dpmval.report.checks`, so a table and its check never disagree. One module per
section (collisions, bed, reference, ergun, bench, oblique) over the cells they share
(cells); empty on purpose: importing one loads only what it needs.
"""
