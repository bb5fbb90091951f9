"""The mission executor (``mission_executor.MissionExecutor``, set up by ``options.ExecutorOptions``;
its flying loop in ``flight_loop``) and its phases, a module each, in the order a run meets them:

1. ``preflight``: everything checked before anything moves; within it ``registration`` (where the
   ROV's dead-reckoned frame sits in the plan frame), ``ugps`` (registering it by the Water Linked
   UGPS) and ``radio`` (one radio for the pair);
2. arming, after the operator's confirmation: ``vehicle_control`` (GUIDED, armed, holding,
   disarmed); ``contact_watch`` from then on;
3. ``approach``: both vehicles to the plan's start (flown by ``flight_loop``);
4. the plan, cycle by cycle (``flight_loop``): ``plan_track`` (where each should be at plan time t), ``mission_clock``
   (the vehicles' time), ``estimation`` (each position, checked by an independent filter),
   ``guidance`` and ``vehicle_guidance`` (the setpoints), ``envelope`` (every setpoint judged on its
   way to the link), ``sync`` (the plan clock's rate), ``tether_monitor``, ``failsafe_watch`` over
   ``failsafes``, ``ugps`` (the ROV's map kept on its fixes), ``snapshot`` (the picture on the bus);
5. ``replan``: from where the vehicles are, when one strays, an obstacle is reported, or to return;
6. ``mission_end``: done, the hold at the goals, an abort; ``release`` (what each vehicle does
   once CoralGuide leaves it);
7. ``resume``: ``coralguide run --resume``, a new executor finishing a run whose executor was killed.

The executor publishes on the bus (``mission.events``) and imports nothing else of ``mission``;
the command line, the console and the sweep sit above it.
"""
