"""Settings precedence (defaults < TOML < environment < explicit) and refusal of bad values."""

from __future__ import annotations

from pathlib import Path

import pytest

from articulation.errors import ConfigError
from articulation.service.config import Settings, load_settings


def write(tmp_path, text) -> Path:
    p = tmp_path / "articulation.toml"
    p.write_text(text)
    return p


def test_defaults_bind_to_loopback():
    s = load_settings(env={})
    assert s == Settings()
    assert s.host == "127.0.0.1" and s.port == 8000
    assert s.db_path == Path("articulation-data") / "articulation.sqlite3"


def test_precedence_file_then_env_then_explicit(tmp_path):
    cfg = write(
        tmp_path,
        '[service]\nport = 9001\nhost = "127.0.0.2"\ndata_dir = "store"\n'
        'vehicles = ["a", "b"]\nhealth_snapshot_interval_s = 30\n',
    )
    s = load_settings(cfg, env={})
    assert (s.port, s.host, s.vehicles, s.health_snapshot_interval_s) == (
        9001,
        "127.0.0.2",
        ("a", "b"),
        30,
    )
    assert s.data_dir == (tmp_path / "store").resolve()  # relative to the file
    env = {
        "ARTICULATION_PORT": "9002",
        "ARTICULATION_VEHICLES": "c, d",
        "ARTICULATION_HOST": "",
    }  # empty means unset
    s = load_settings(cfg, env=env)
    assert (s.port, s.host, s.vehicles) == (9002, "127.0.0.2", ("c", "d"))
    s = load_settings(cfg, env=env, port=9003, host=None)
    assert (s.port, s.host) == (9003, "127.0.0.2")
    s = load_settings(env={"ARTICULATION_CONFIG": str(cfg)})
    assert s.port == 9001


@pytest.mark.parametrize(
    "text,fragment",
    [
        ("[service]\nprot = 1\n", "unknown [service] keys ['prot']"),
        ("[service]\nport = 70000\n", "port must be an integer in [0, 65535], was 70000"),
        ("[service]\nport = true\n", "port must be an integer"),
        ('[service]\nsqlite_synchronous = "sometimes"\n', "sqlite_synchronous must be one of"),
        ("[service]\nhealth_snapshot_interval_s = -1\n", "health_snapshot_interval_s"),
        ('[service]\nvehicles = ["ok", "not ok"]\n', "'not ok'"),
        ('[service]\nvehicles = "a"\n', "vehicles must be a list"),
        ("[service\n", "not valid TOML"),
    ],
)
def test_bad_config_files_are_refused_naming_the_key(tmp_path, text, fragment):
    with pytest.raises(ConfigError) as exc:
        load_settings(write(tmp_path, text), env={})
    assert fragment in str(exc.value)


def test_bad_environment_and_overrides_are_refused(tmp_path):
    with pytest.raises(ConfigError, match="ARTICULATION_PORT must be of type int, was 'eighty'"):
        load_settings(env={"ARTICULATION_PORT": "eighty"})
    with pytest.raises(ConfigError, match="unknown settings"):
        load_settings(env={}, colour="red")
    with pytest.raises(ConfigError, match="cannot read config file"):
        load_settings(tmp_path / "missing.toml", env={})


@pytest.mark.parametrize(
    "key,value,fragment",
    [
        ("header_timeout_s", 0, "header_timeout_s must be a number of seconds in (0, 3600]"),
        ("body_timeout_s", float("nan"), "body_timeout_s must be a number of seconds"),
        ("keep_alive_timeout_s", 3601, "keep_alive_timeout_s must be a number of seconds"),
        ("keep_alive_timeout_s", True, "keep_alive_timeout_s must be a number of seconds"),
        ("max_connections", 0, "max_connections must be an integer in [1, 1000000]"),
    ],
)
def test_server_guard_settings_are_range_checked(key, value, fragment):
    with pytest.raises(ConfigError) as exc:
        Settings(**{key: value})
    assert fragment in str(exc.value)


def test_server_guard_settings_come_from_the_environment():
    s = load_settings(
        env={"ARTICULATION_HEADER_TIMEOUT_S": "2.5", "ARTICULATION_MAX_CONNECTIONS": "64"}
    )
    assert (s.header_timeout_s, s.max_connections, s.body_timeout_s) == (2.5, 64, 60.0)


def test_only_the_given_environment_is_read(monkeypatch):
    monkeypatch.setenv("ARTICULATION_PORT", "1234")
    assert load_settings(env={}).port == 8000  # an injected env replaces os.environ
    assert load_settings().port == 1234  # the default is os.environ, read at the call
    assert Settings().port == 8000  # Settings(...) alone reads no environment


def test_environment_names_are_exact_and_text_is_converted_by_type():
    s = load_settings(
        env={
            "articulation_port": "1",
            "ARTICULATION_VEHICLES": " , ",
            "ARTICULATION_HEALTH_SNAPSHOT_INTERVAL_S": "30",
            "ARTICULATION_DATA_DIR": "rel/store",
            "OTHER_PORT": "2",
        }
    )
    assert (s.port, s.vehicles, s.health_snapshot_interval_s) == (8000, (), 30.0)
    assert s.data_dir == Path("rel/store")  # relative to the working directory, as given
    with pytest.raises(
        ConfigError, match="ARTICULATION_DECODE_WAIT_S must be of type float, was 'soon'"
    ):
        load_settings(env={"ARTICULATION_DECODE_WAIT_S": "soon"})
    with pytest.raises(ConfigError, match="vehicles: id '\\[\"a\"\\]' does not match"):
        load_settings(env={"ARTICULATION_VEHICLES": '["a"]'})  # a comma list, not JSON


def test_settings_are_frozen_and_hashable():
    s = load_settings(env={}, vehicles=["a", "b"])
    assert s.vehicles == ("a", "b") and hash(s) == hash(Settings(vehicles=("a", "b")))
    with pytest.raises(ValueError, match="frozen"):
        s.port = 1


@pytest.mark.parametrize(
    "overrides, fragment",
    [
        ({"port": 8000.0}, "port must be an integer in [0, 65535], was 8000.0"),
        ({"port": "8000"}, "port must be an integer in [0, 65535], was '8000'"),
        ({"data_dir": 5}, "data_dir: "),
        ({"log_level": 5}, "log_level: "),
        ({"vehicles": "ab"}, "vehicles must be a list of vehicle ids, was 'ab'"),
        ({"host": ""}, "host must be a non-empty string, was ''"),
        ({"db_filename": "a/b"}, "db_filename must be a plain file name, was 'a/b'"),
        ({"health_snapshot_interval_s": float("inf")}, "positive number of seconds, was inf"),
    ],
)
def test_bad_explicit_values_are_config_errors_naming_key_and_value(overrides, fragment):
    with pytest.raises(ConfigError) as exc:
        load_settings(env={}, **overrides)
    assert fragment in str(exc.value)


def test_unknown_keys_passed_to_settings_are_refused_by_name(tmp_path):
    with pytest.raises(ConfigError, match="unknown setting 'prot'"):
        Settings(prot=1)
    with pytest.raises(ConfigError, match="data_dir must be a string, was 5"):
        load_settings(write(tmp_path, "[service]\ndata_dir = 5\n"), env={})


def test_lower_case_synchronous_and_int_seconds_are_accepted():
    s = load_settings(env={"ARTICULATION_SQLITE_SYNCHRONOUS": "normal"}, decode_wait_s=3)
    assert (s.sqlite_synchronous, s.decode_wait_s) == ("NORMAL", 3.0)


def test_the_store_url_is_checked_and_its_password_never_shown(tmp_path):
    url = "postgresql://bus:s3cret@db.example:5433/fleet"
    s = load_settings(env={"ARTICULATION_STORE": url}, data_dir=tmp_path)
    assert s.store == s.store_target == url
    assert s.store_label == "postgresql://bus:***@db.example:5433/fleet"
    assert "s3cret" not in repr(s) and "s3cret" not in str(s)
    assert Settings(data_dir=tmp_path).store_target == tmp_path / "articulation.sqlite3"
    assert Settings(store="").store is None  # an empty value is the SQLite default
    p = tmp_path / "c.toml"
    p.write_text(f'[service]\nstore = "{url}?password=other"\n')
    assert "other" not in load_settings(p, env={}).store_label
    for bad, fragment in (
        ("mysql://bus:s3cret@db/fleet", "store must be a postgresql://"),
        ("postgresql://bus:s3cret@db:0x10/fleet", "port must be a number"),
        (5432, "store must be a postgresql:// URL, was 5432"),
    ):
        with pytest.raises(ConfigError, match=fragment) as caught:
            Settings(store=bad)
        assert "s3cret" not in str(caught.value)
