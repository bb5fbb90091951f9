"""``coralguide evaluate --fly``: many missions flown, each on its own simulator, one table.

The pieces, one job each: ``spec`` draws the runs (scenario, starts and goals, first vehicle,
current) from seeds; ``flight`` plans, flies and analyses one run and returns its row;
``backends`` runs them on a process pool or a Dask cluster; ``sweep`` drives a backend with
the table, the progress bar and Ctrl-C; ``table`` is the CSV; ``summary`` the figures and
the worst runs with the command that replays each.

``mission`` never imports ``sitl``: the composition root (``coralguide/cli.py``) hands in the
function that starts a simulator, as a picklable reference the workers call.
"""
