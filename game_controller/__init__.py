"""Game controller: SPL rules on sim time, GameController3 packets, automatic referee.

* ``rules``: ``GameControllerRules`` the pure state machine (step / apply / summary);
* ``referee``: ``AutoReferee`` the world's referee facts -> calls (pure, used by the rules);
* ``profile`` and ``profiles/*.json``: rule profiles (champions_cup, challenge_shield, custom);
* ``commands``: manual commands (msgspec Structs); ``decisions``: ``GcDecision`` records;
* ``placement``: where the ball and robots are put; ``summary``: the ``gc`` summary block;
* ``wire``: RoboCupGameControlData v18 / ReturnData v4; ``udp_bridge``: the optional UDP
  bridge (the only I/O besides ``process``, the zenoh adapter).
"""
