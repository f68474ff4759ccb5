"""Team communication: the 128-byte team message (team_message), the robots' TeamChannel
(team_channel: world relay in simulation, direct zenoh outside it) and the channel-model
benchmark (bench). The simulated network itself is world_sim.channel; docs/teamcomm.md."""
