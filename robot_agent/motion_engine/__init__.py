"""The robot's motion engine (100 Hz motion cycle), after the Nao Devils 2011 report.

The engine is pure algorithms: no transport, no I/O beyond reading the parameter files at
start-up, no clock, no DART. SI units inside (m, s, rad); ``provider`` converts to the
stack's mm. The benchmark modules beside it (``benchmark``, ``walk_bench``,
``kick_standup_bench``, ``motion_bench``) time it, print progress and drive the DART Nao
of ``world_sim``.

* ``nao_model``: the Nao H25 joints, limits, links, masses (spl-facts, nao.urdf);
  ``poses``: 2-D poses (compose, relative, wrap);
* ``kinematics``: leg forward kinematics, closed-form leg IK with the shared 45-degree
  HipYawPitch, centre of mass;
* ``zmp_controller``: ZMP/IP preview controller (Riccati gains) with the observer;
* ``pattern_generator``: speed requests / walk targets -> footsteps -> per-tick plan,
  after-preview pose;
* ``zmp_reference``: the reference ZMP (Bezier curves over foot-fixed polygons);
* ``swing_leg``: the swing foot (B-spline over 9 control points);
* ``walking_engine``: the tick: plan, controller, swing leg, IK, arms, GyroTilt, fall
  detection, output filter, planned body motion and odometry;
* ``kick_engine``: the dynamic kick; ``special_actions``: key-frame motions;
* ``motion_selector``: walk / kick / special action / stand with safe handovers;
* ``provider``: the stack modules (``DortmundWalkProvider``, with sensors
  ``DortmundWalkSensorProvider``);
* ``parameters`` and ``params/``: the strictly validated parameter files.
"""
