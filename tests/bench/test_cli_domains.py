"""``bench domains``: what a user sees, and what bad input gets."""

import json
import subprocess
import sys

import domains

BENCH = [sys.executable, "-c", "from bench.cli import main; main()"]


def bench(*args):
    return subprocess.run([*BENCH, *args], capture_output=True, text=True, timeout=120)


def test_domains_json_lists_every_domain_with_nominals_read_from_the_engine():
    result = bench("domains", "--json")
    assert result.returncode == 0, result.stderr
    data = json.loads(result.stdout)  # nothing but JSON on stdout (pybullet's C prints are silenced)
    assert list(data) == domains.list_domains()
    ant = data["pybullet/ant"]
    assert set(ant["params"]) == {"friction", "torso_mass", "force", "gravity"}
    assert ant["params"]["force"] == {"nominal": 2.5, "field": "robot.power"}
    assert ant["params"]["gravity"]["nominal"] == 9.8
    mass, *inertia = data["mujoco/ant"]["params"]["torso_mass"]["nominal"]  # [m, Ixx, Iyy, Izz], scaled together
    assert mass == 0.32724923474893675 and len(inertia) == 3 and min(inertia) > 0
    assert data["mujoco/double_pendulum"]["params"]["force"]["nominal"] == [500.0]
    assert ant["splits"]["train"]["friction"] == [[1.0, 1.0]]
    assert ant["splits"]["extreme"]["force"] == [[0.76, 0.84], [1.16, 1.24]]
    assert data["pybullet/double_pendulum"]["splits"]["random"]["pole2_mass"] == [[0.95, 1.05]]
    assert set(data["nchain"]["params"]) == {"hidden_values", "beta_a", "beta_b"}


def test_domains_table_names_parameters_and_splits():
    result = bench("domains", "mujoco/ant")
    assert result.returncode == 0, result.stderr
    for word in ("friction", "torso_mass", "force", "gravity", "extreme", "0.327249"):
        assert word in result.stdout


def test_unknown_domain_exits_2_and_lists_the_known_ones():
    result = bench("domains", "ant")
    assert result.returncode == 2
    assert "unknown domain 'ant'" in result.stderr and "pybullet/ant" in result.stderr
    assert "Traceback" not in result.stderr


def test_unknown_option_exits_2():
    assert bench("domains", "--bogus").returncode == 2
