"""What the tests of several rooms share: the flight harness and the fault campaign's figures,
the simulators' fixtures, loopback proxies and routers, in-memory links, sample plans and consoles."""
