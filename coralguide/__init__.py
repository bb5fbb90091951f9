"""CoralGuide planning core: tether-aware planning for a tethered ASV-AUV pair.

Pure computation (numpy, scipy): no sockets, threads or clocks. ``coralguide.cli``
is the composition root and the only module here that imports the other rooms.
"""

__version__ = "0.1.0"
