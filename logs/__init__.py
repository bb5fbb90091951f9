"""Run logs: MCAP recording (``logs.recorder``), the live Foxglove view (``logs.live``),
reading (``logs.reader``) and the post-run analysis (``logs.analysis``, ``coralguide analyze``).

``logs`` imports ``coralguide`` (plan files, metrics, world and tether geometry) and
nothing else of this project.
"""
