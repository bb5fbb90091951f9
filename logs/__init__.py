"""Run logs: MCAP recording, reading and deviation analysis (not built yet)."""
