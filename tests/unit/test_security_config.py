"""Credentials, the hub's access control and the counting of its log (match_runtime/security.py)."""

import json
import os
import threading
import time

import pytest
import zenoh

from match_runtime import security
from match_runtime.keys import KeySpace
from match_runtime.transport import free_loopback_port, open_session, session_config

ROBOTS = [(1, 1), (1, 2), (2, 1)]


@pytest.fixture
def creds(tmp_path):
    endpoint = f"tcp/127.0.0.1:{free_loopback_port()}"
    match_creds = security.generate_credentials("sec1", ROBOTS, tmp_path / "security", endpoint)
    security.write_hub_config(match_creds, KeySpace("sec1"), ROBOTS)
    return match_creds


def test_credentials_files_are_private_and_complete(creds):
    assert creds.folder.stat().st_mode & 0o777 == 0o700
    for path in [creds.path(u) for u in creds.by_user] + [creds.dictionary_file, creds.hub_config_file]:
        assert path.stat().st_mode & 0o777 == 0o600, path
    lines = creds.dictionary_file.read_text().splitlines()
    assert sorted(line.split(":")[0] for line in lines) == sorted(creds.by_user)
    assert {"robot-1-1", "robot-1-2", "robot-2-1", "world", "gc", "control", "supervisor"} == set(creds.by_user)
    loaded = security.load_credentials(creds.robot_path(1, 2))
    assert (loaded.role, loaded.team, loaded.player, loaded.endpoint) == ("robot", 1, 2, creds.endpoint)
    assert security.load_credentials(creds.path("world")).hub_config == str(creds.hub_config_file)
    assert loaded.hub_config is None


def test_readable_or_broken_credentials_are_refused(creds, tmp_path):
    path = creds.path("gc")
    os.chmod(path, 0o644)
    with pytest.raises(security.CredentialsError, match="chmod 600"):
        security.load_credentials(path)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"match_id": "x", "user": "u", "password": "p", "role": "referee"}))
    os.chmod(bad, 0o600)
    with pytest.raises(security.CredentialsError, match="role"):
        security.load_credentials(bad)
    with pytest.raises(security.CredentialsError):
        security.load_credentials(tmp_path / "missing.json")


def test_access_control_allows_each_role_only_its_keys():
    keys = KeySpace("sec1")
    acl = security.access_control(keys, ROBOTS)
    assert acl["enabled"] and acl["default_permission"] == "deny"
    rules = {rule["id"]: rule for rule in acl["rules"]}
    assert all(rule["permission"] == "allow" for rule in rules.values())
    policies = {policy["id"]: policy for policy in acl["policies"]}
    subjects = {subject["id"]: subject["usernames"] for subject in acl["subjects"]}
    assert subjects["robot-1-2"] == ["robot-1-2"]

    def puts(user):
        return {key for rule_id in policies[user]["rules"] for key in rules[rule_id]["key_exprs"]
                if "put" in rules[rule_id]["messages"] and "ingress" in rules[rule_id]["flows"]}

    assert puts("robot-1-2") == {keys.robot_answer(1, 2), keys.robot_hello(1, 2), keys.team_messages(1)}
    assert puts("gc") == {keys.gc_answer, keys.gc_hello}
    assert puts("control") == set()
    assert puts("world") == {keys.robot_sensors(*r) for r in ROBOTS} | {keys.gc_input, f"{keys.prefix}/world/**"}
    for user in policies:
        assert "egress" in policies[user]["rules"]
    assert rules["egress"]["flows"] == ["egress"]


def test_client_config_and_session_config(creds):
    robot = creds[security.robot_user(1, 1)]
    conf = security.client_config(robot, creds.endpoint)
    assert conf["mode"] == "client" and conf["connect"]["endpoints"] == [creds.endpoint]
    assert conf["transport"]["auth"]["usrpwd"] == {"user": "robot-1-1", "password": robot.password}
    with pytest.raises(ValueError, match="does not listen"):
        session_config(listen="tcp/127.0.0.1:0", credentials=robot)
    hub = security.hub_session_config(creds["world"], listen="tcp/127.0.0.1:7000")
    assert hub["mode"] == "router" and hub["listen"]["endpoints"] == ["tcp/127.0.0.1:7000"]
    assert hub["transport"]["auth"]["usrpwd"]["dictionary_file"] == str(creds.dictionary_file)
    session_config(credentials=creds.path("world"))  # a valid zenoh config
    session_config(credentials=robot)


def test_log_monitor_counts_denials_and_refused_sessions(tmp_path):
    monitor = security.HubLogMonitor(tmp_path / "world.log")
    lines = [
        "2026-01-01T00:00:00Z TRACE rx-1 zenoh::net::routing::interceptor: Msg intercepted!",
        "\x1b[2m2026\x1b[0m DEBUG acc-0 zenoh_transport::unicast::establishment::accept: UsrPwd extension - "
        "Recv OpenSyn. Invalid password. at /root/x.rs:424.",
        "DEBUG acc-0 zenoh_transport::unicast::establishment::accept: UsrPwd extension - Recv InitSyn. "
        "Expected extension. at /root/x.rs:380.",
        "DEBUG acc-0 zenoh_transport::unicast::establishment::accept: New transport link accepted from ab12 to cd",
        "2026 world_sim.server INFO all participants joined",
    ]
    read_end, write_end = os.pipe()
    with os.fdopen(write_end, "wb") as out:
        out.write(("\n".join(lines + [lines[0]]) + "\n").encode())
    monitor.attach(os.fdopen(read_end, "rb"))
    monitor.join()
    assert monitor.summary() == {"acl_denied": 2, "auth_failed": 2, "sessions": 1, "auth_failures": {
        "Recv InitSyn. Expected extension": 1, "Recv OpenSyn. Invalid password": 1}}
    assert (tmp_path / "world.log").read_text().count("Msg intercepted!") == 2


def test_hub_enforces_the_acl_between_real_sessions(creds):
    """The world's session is the hub; a robot's puts outside its own keys never arrive."""
    keys = KeySpace("sec1")
    got: list[str] = []
    arrived = threading.Event()
    with open_session(credentials=creds["world"]) as world:
        world.declare_subscriber(f"{keys.prefix}/**", lambda s: (got.append(str(s.key_expr)), arrived.set()))
        with open_session(credentials=creds[security.robot_user(1, 1)]) as robot:
            time.sleep(0.3)
            for key in (keys.gc_answer, keys.robot_answer(1, 2), keys.robot_sensors(2, 1),
                        f"{keys.prefix}/robot/*/*/answer", keys.robot_answer(1, 1)):
                robot.put(key, b"x")
            assert arrived.wait(5.0)
            time.sleep(0.3)
        wrong = security.Credentials("sec1", "gc", "guessed", "gc", endpoint=creds.endpoint)
        conf = security.client_config(wrong, creds.endpoint)
        conf["connect"]["timeout_ms"] = 500
        with pytest.raises(zenoh.ZError):
            zenoh.open(zenoh.Config.from_json5(json.dumps(conf)))
    assert got == [keys.robot_answer(1, 1)]
