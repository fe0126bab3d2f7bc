"""Watching a bed run while it goes: a self-contained ``live.html`` and a terminal table.

Everything is read from the case's reduced store (``reduced/series.csv``,
``reduced/snap/*.npz``, the pressure function objects, ``reduced/wall_s.json``,
``case.json``), so the same page is built for a run on this machine, one on a SLURM node
(the case on the shared file system), an interrupted or a finished one. The reducer
refreshes the page as snapshots arrive (:class:`dpmval.live.page.LiveHook`);
``dpmval watch`` builds it on demand.
"""
