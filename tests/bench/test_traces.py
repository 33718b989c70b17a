"""Traces: rerun recordings a researcher can open, holding what the store says happened."""

import json
import os
import shutil
import sqlite3
import subprocess
import sys
import types
from pathlib import Path

import mujoco
import numpy as np
import pytest

import domains
from bench.worker import traces
from tests.bench.inprocess import cli

pytestmark = pytest.mark.slow  # trains, runs `bench` or builds a wheel: not in the fast loop (`-m "not slow"`)

pytest.importorskip("rerun")
BENCH = [sys.executable, "-c", "from bench.cli import main; main()"]
RERUN = str(Path(sys.executable).with_name("rerun")) if Path(sys.executable).with_name("rerun").exists() else "rerun"


def bench(*args, **kwargs):
    return subprocess.run([*BENCH, *args], capture_output=True, text=True, timeout=600, **kwargs)


@pytest.fixture(scope="module")
def traced_run(shared_run):
    def build(out):
        args = ["run", "--suite", "smoke", "--agents", "clac,sac", "--seeds", "1", "--trace", "1", "--out", str(out)]
        result = bench(*args)
        assert result.returncode == 0, result.stderr
        (run_dir,) = out.iterdir()
        return run_dir

    return shared_run("smoke-traced", build)


def stored_episodes(run_dir):
    with sqlite3.connect(run_dir / "results.sqlite") as db:
        rows = db.execute("SELECT job_id, split, idx, episode_return, params, trace FROM episodes").fetchall()
    return [dict(zip(("job", "split", "idx", "return", "params", "trace"), r, strict=True)) for r in rows]


def test_recordings_exist_and_rerun_verifies_them(traced_run):
    files = sorted((traced_run / "traces").glob("*.rrd"))
    jobs = ["nchain-clac-s0", "nchain-sac-s0", "pybullet-double-pendulum-clac-s0", "pybullet-double-pendulum-sac-s0"]
    expected = {f"{j}{s}.rrd" for j in jobs for s in ("", "-training")}  # one evaluation recording per job
    assert {f.name for f in files} == expected
    result = subprocess.run([RERUN, "rrd", "verify", *map(str, files)], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr


def test_traced_episodes_hold_the_stored_rewards_and_factors(traced_run):
    traced = [e for e in stored_episodes(traced_run) if e["trace"]]
    assert len(traced) == 4 * 3  # one episode per job and split
    assert all(e["idx"] == 0 for e in traced)
    for e in traced:
        assert e["trace"] == f"traces/{e['job']}.rrd"  # the job's recording, its split under its own root
        data = {
            k.removeprefix(f"/{e['split']}"): v
            for k, v in traces.read(traced_run / e["trace"]).items()
            if k.startswith(f"/{e['split']}/")
        }
        rewards = data["/episode/0/reward"]["steps"]
        total = sum(v["Scalars:scalars"][0] for v in rewards.values())
        assert total == pytest.approx(e["return"], abs=1e-6), e["trace"]
        assert sorted(rewards) == list(range(1, len(rewards) + 1))
        for name, factor in json.loads(e["params"]).items():
            assert data[f"/episode/0/params/{name}"]["static"]["Scalars:scalars"] == pytest.approx(
                np.atleast_1d(factor)
            )
            assert f"/episode/0/physics/{name}" in data
        for path in ("return", "action", "policy/mean", "policy/std"):
            assert f"/episode/0/{path}" in data, path
        if "-clac-" in e["job"]:
            for path in ("marginal/mean", "marginal/std", "information", "beta"):
                assert f"/episode/0/{path}" in data, path
        if e["job"].startswith("pybullet"):
            bodies = [k for k in data if k.startswith("/episode/0/scene/bodies/") and not k.endswith("/shape")]
            assert "/episode/0/scene/bodies/pole2" in bodies
            assert all("Transform3D:translation" in data[b]["steps"][1] for b in bodies)
            assert "/episode/0/scene/ground" in data and "/episode/0/scene/torso_path" in data
        else:
            assert "/episode/0/scene/states" in data and "/episode/0/scene/agent" in data


def test_a_jobs_recording_holds_every_split_side_by_side(traced_run):
    """One recording per job: train, random and extreme each under their own root, a column each in its layout
    (the blueprint names them), each opening on the split's traced episode."""
    path = traced_run / "traces" / "pybullet-double-pendulum-sac-s0.rrd"
    data = traces.read(path)
    roots = {k.split("/")[1] for k in data if k.count("/") > 2}
    assert roots == {"train", "random", "extreme"}
    layout = traces.read_layout(path)  # its blueprint, read back
    assert sorted(layout["containers"]) == ["extreme", "random", "train"]  # a column each
    for split in ("train", "random", "extreme"):
        (scene,) = [name for name, origin in layout["views"].items() if origin == f"/{split}/episode/0/scene"]
        assert scene.startswith(f"{split}: draw 0, return ")
    listed = {t["file"]: t for t in report_listing(traced_run)}
    shown = listed["traces/pybullet-double-pendulum-sac-s0.rrd"]
    assert shown["job_id"] == "pybullet-double-pendulum-sac-s0" and shown["splits"] == ["train", "random", "extreme"]


def report_listing(run_dir):
    from bench.results import report

    return report.trace_listing(run_dir)


def test_training_recording_has_the_curve_and_the_agents_quantities(traced_run):
    data = traces.read(traced_run / "traces" / "nchain-clac-s0-training.rrd")
    assert data["/curve/episode_return"]["steps"]
    for name in ("actor_loss", "critic_loss", "beta", "mutual_information", "marginal_mean", "marginal_std"):
        assert f"/train/{name}" in data, name


MUJOCO_GEOMS = {  # two geoms of each MuJoCo-family robot, read straight from the engine
    "mujoco/ant": ("torso_geom", "aux_1_geom"),
    "dmc/ant": ("torso", "thigh_front_left"),
    "dmc/double_pendulum": ("pole_1", "pole_2"),
}


@pytest.mark.parametrize("domain_id", ["pybullet/ant", *MUJOCO_GEOMS])
def test_a_pose_read_back_matches_the_engine(domain_id, tmp_path):
    env = domains.make(domain_id, split="random", seed=0)
    _, info = env.reset(seed=0)
    recording = traces.EpisodeTrace(tmp_path / "t.rrd", "job", "random")
    recording.start(0, env, info)
    rng = np.random.default_rng(0)
    engine = {}
    u = env.unwrapped
    for t in range(1, 16):
        action = rng.uniform(-1, 1, env.action_space.shape).astype(np.float32)
        env.step(action)
        recording.step(t, env, action, 0.0, None)
        if t == 10:  # the engine's own state, read here without the tracer's code
            if domain_id.startswith("pybullet"):
                body = u.robot.robot_body.bodies[u.robot.robot_body.bodyIndex]
                engine["torso"] = u._p.getBasePositionAndOrientation(body)
                engine["aux_1"] = u._p.getLinkState(body, 2)[:2]  # link 2 is the hip's aux_1
                assert u._p.getJointInfo(body, 2)[12] == b"aux_1"
            else:
                quat = np.zeros(4)
                for name in MUJOCO_GEOMS[domain_id]:
                    g = u.model.geom(name).id
                    mujoco.mju_mat2Quat(quat, u.data.geom_xmat[g])
                    engine[name] = (u.data.geom_xpos[g].copy(), [quat[1], quat[2], quat[3], quat[0]])
    recording.end()
    recording.close()
    data = traces.read(tmp_path / "t.rrd")
    assert "/episode/0/scene/torso_path" in data
    for name, (pos, quat) in engine.items():
        pose = data[f"/episode/0/scene/bodies/{name}"]["steps"][10]
        np.testing.assert_allclose(pose["Transform3D:translation"][0], pos, atol=1e-5)
        np.testing.assert_allclose(pose["Transform3D:quaternion"][0], quat, atol=1e-5)


def test_bench_trace_lists_and_opens(traced_run):
    listed = bench("trace", str(traced_run))
    assert listed.returncode == 0, listed.stderr
    assert "nchain-clac-s0" in listed.stdout and "training" in listed.stdout
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    opened = bench("trace", str(traced_run), "--job", "nchain-sac-s0", "--split", "extreme", "--open", env=env)
    assert opened.returncode == 0, opened.stderr
    assert "no display here" in opened.stdout and "traces/nchain-sac-s0.rrd" in opened.stdout  # it holds extreme
    curve = bench("trace", str(traced_run), "--job", "nchain-sac-s0", "--split", "training", "--open", env=env)
    assert curve.returncode == 0 and "nchain-sac-s0-training.rrd" in curve.stdout
    missing = bench("trace", str(traced_run), "--job", "nope", "--split", "extreme")
    assert missing.returncode == 2 and "no trace for job 'nope'" in missing.stderr


def test_report_links_the_traces(traced_run):
    report = (traced_run / "report.md").read_text()
    assert "## Traces" in report and "(traces/nchain-clac-s0.rrd)" in report


def test_tracing_is_off_by_default(tmp_path):
    result = bench(
        "run", "--suite", "smoke", "--agents", "sac", "--domains", "nchain", "--seeds", "1", "--out", str(tmp_path)
    )
    assert result.returncode == 0, result.stderr
    (run_dir,) = tmp_path.iterdir()
    assert not (run_dir / "traces").exists()
    assert shutil.which(RERUN) or Path(RERUN).exists()


def test_trace_compare_puts_one_jobs_worst_episodes_on_two_splits_side_by_side(traced_run, tmp_path):
    """One recording of the job whose extreme episode is the lowest: its lowest train and extreme episodes,
    re-run from the kept policy, each under its split, giving the stored returns, with the factors of its
    draw, a bar chart of the returns, a summary on the `episode` timeline and a layout that shows both."""
    from bench.results import report

    run = tmp_path / "run"
    shutil.copytree(traced_run, run)
    result = cli("trace", str(run), "--compare", "train,extreme", "--domain", "pybullet/double_pendulum")
    assert result.returncode == 0, result.stderr
    rows = [e for e in report.load(run)["episodes"]["deterministic"] if e["domain"] == "pybullet/double_pendulum"]
    job = min((e for e in rows if e["split"] == "extreme"), key=lambda e: e["return"])["job_id"]
    path = run / "traces" / f"{job}-compare-train-extreme-deterministic.rrd"
    assert path.is_file() and "the stored return" in result.stdout and "not the stored" not in result.stdout
    verified = subprocess.run([RERUN, "rrd", "verify", str(path)], capture_output=True, text=True, timeout=300)
    assert verified.returncode == 0, verified.stderr
    data = traces.read(path)
    for split in ("train", "extreme"):
        mine = sorted((e for e in rows if e["job_id"] == job and e["split"] == split), key=lambda e: e["return"])[:3]
        assert mine
        for k, e in enumerate(mine):  # worst first, each the stored episode of its draw
            rewards = data[f"/{split}/episode/{k}/reward"]["steps"]
            assert sum(v["Scalars:scalars"][0] for v in rewards.values()) == pytest.approx(e["return"], abs=1e-6)
            for name, factor in e["params"].items():
                assert data[f"/{split}/episode/{k}/params/{name}"]["static"]["Scalars:scalars"] == pytest.approx(
                    np.atleast_1d(factor)
                )
            assert any(p.startswith(f"/{split}/episode/{k}/scene/bodies/") for p in data)
            assert data[f"/{split}/summary/return"]["episodes"][k]["Scalars:scalars"] == pytest.approx([e["return"]])
        (bars,) = data[f"/{split}/returns"]["static"]["BarChart:values"]  # a tensor: its shape and values
        assert bars["buffer"] == pytest.approx([e["return"] for e in mine])
    # the layout, read back: one column per split, each with its episodes' scenes titled by draw and return
    layout = traces.read_layout(path)
    assert sorted(layout["containers"]) == ["extreme", "train"]
    worst = min((e for e in rows if e["job_id"] == job and e["split"] == "extreme"), key=lambda e: e["return"])
    assert layout["views"][f"extreme: draw {worst['idx']}, return {worst['return']:.1f}"] == "/extreme/episode/0/scene"
    listed = {t["file"]: t for t in report.trace_listing(run)}  # what `bench trace RUN` lists
    shown = listed[f"traces/{path.name}"]
    assert (shown["job_id"], shown["split"]) == (job, "train vs extreme (deterministic)")
    for bad, says in ((["--compare", "train"], "two different splits"), (["--compare", "train,wide"], "no determ")):
        refused = cli("trace", str(run), *bad)
        assert refused.returncode == 2 and says in refused.stderr, refused.stderr


def test_trace_compare_re_runs_a_shipped_entrys_policies(tmp_path):
    """A board's entry by name: its policies re-run through a run directory made from it, as `bench sweep` does."""
    result = cli("trace", "quick/sac", "--compare", "train,extreme", "--worst", "1", "--out", str(tmp_path))
    assert result.returncode == 0, result.stderr
    (made,) = tmp_path.glob("*/traces/*-compare-train-extreme-deterministic.rrd")
    assert "the stored return" in result.stdout and "not the stored" not in result.stdout
    assert {"/train/episode/0/reward", "/extreme/episode/0/reward"} <= set(traces.read(made))


def test_a_recordings_shapes_are_the_models_own_geoms(tmp_path):
    """Each body is drawn as its geom is: the MuJoCo pendulum's poles as capsules of the model's radius and
    length (they were flat boxes once), and a mesh geom as its mesh (none of the shipped robots has one)."""
    env = domains.make("mujoco/double_pendulum", split="train", seed=0)
    _, info = env.reset(seed=0)
    model = env.unwrapped.model
    recording = traces.EpisodeTrace(tmp_path / "t.rrd", "job", "train")
    recording.start(0, env, info)
    recording.end()
    recording.close()
    data = traces.read(tmp_path / "t.rrd")
    for name in ("cpole", "cpole2", "cart"):
        shape = data[f"/episode/0/scene/bodies/{name}/shape"]["static"]
        radius, half = model.geom(name).size[:2]
        assert shape["Capsules3D:lengths"] == pytest.approx([2 * half]) and shape["Capsules3D:radii"] == pytest.approx(
            [radius]
        )
    xml = """<mujoco><asset><mesh name="tetra" vertex="0 0 0  1 0 0  0 1 0  0 0 1"/></asset><worldbody>
      <body name="b" pos="0 0 1"><freejoint/><geom name="piece" type="mesh" mesh="tetra"/></body>
    </worldbody></mujoco>"""

    class Engine:  # what MujocoScene reads of an environment: its model and data
        def __init__(self):
            self.model = mujoco.MjModel.from_xml_string(xml)
            self.data = mujoco.MjData(self.model)
            mujoco.mj_forward(self.model, self.data)

    scene = traces.MujocoScene(Engine())
    kind, (vertices, faces) = scene.shapes()["piece"]
    assert kind == "mesh" and vertices.shape == (4, 3) and faces.shape == (4, 3)
    rr = traces._rr()
    rec = rr.RecordingStream("capbench", recording_id="mesh")
    rec.save(str(tmp_path / "m.rrd"))
    traces._log_shapes(rec, rr, "episode/0", scene.shapes())
    rec.flush()
    rec.disconnect()
    mesh = traces.read(tmp_path / "m.rrd")["/episode/0/scene/bodies/piece/shape"]["static"]
    assert np.asarray(mesh["Mesh3D:vertex_positions"]) == pytest.approx(vertices)


def test_a_pybullet_mesh_shape_is_drawn_from_its_file_at_its_scale(tmp_path):
    """A PyBullet body whose visual shape is a mesh (pybullet_data's duck, an .obj at scale 0.05) is drawn as that
    file, its bytes kept in the recording, scaled as the model says; none of the shipped robots has one."""
    import pybullet
    import pybullet_data
    from pybullet_utils import bullet_client

    client = bullet_client.BulletClient(connection_mode=pybullet.DIRECT)
    try:
        duck = client.loadURDF(str(Path(pybullet_data.getDataPath()) / "duck_vhacd.urdf"))
        part = types.SimpleNamespace(bodies=[duck], bodyIndex=0)
        robot = types.SimpleNamespace(parts={"duck": part}, robot_body=part)  # what the scene reads of a robot
        scene = traces.BulletScene(types.SimpleNamespace(_p=client, robot=robot))
        (name,) = scene.shapes()
        kind, (file, scale) = scene.shapes()[name]
    finally:
        client.disconnect()
    assert kind == "asset" and Path(file).name == "duck.obj" and scale == pytest.approx((0.05, 0.05, 0.05))
    rr = traces._rr()
    rec = rr.RecordingStream("capbench", recording_id="duck")
    rec.save(str(tmp_path / "d.rrd"))
    traces._log_shapes(rec, rr, "episode/0", {name: (kind, (file, scale))})
    rec.flush()
    rec.disconnect()
    shape = traces.read(tmp_path / "d.rrd")[f"/episode/0/scene/bodies/{name}/shape"]["static"]
    assert bytes(np.asarray(shape["Asset3D:blob"][0], dtype=np.uint8)) == Path(file).read_bytes()
    assert np.asarray(shape["Transform3D:scale"]).ravel() == pytest.approx([0.05, 0.05, 0.05])
    assert traces.mesh_file(b"/no/such/mesh.obj") is None and traces.mesh_file(file.replace(".obj", ".dae")) is None


def test_a_jobs_recording_opens_each_split_on_its_worst_episode(tmp_path):
    """Three traced episodes of one split, rewarded 5, -2 and 1 per step, and one that fails: the layout lists the
    failed one first, then by return (the -2 draw, the 1, the 5), each column's first tab being its open scene."""
    env = domains.make("mujoco/double_pendulum", split="train", seed=0)
    recording = traces.JobTrace(tmp_path / "job.rrd", "job", "mujoco/double_pendulum")
    recording.on("extreme")
    for k, reward in [(0, 5.0), (1, -2.0), (2, 1.0), (3, None)]:
        _, info = env.reset(seed=k)
        recording.start(k, env, info)
        action = env.action_space.sample()
        if reward is None:
            recording.fail(1, action, "non-finite action", None)
        else:
            for t in range(1, 4):
                env.step(action)
                recording.step(t, env, action, reward, None)
        recording.end()
    assert [k for k, _ in recording.layout()["extreme"]] == [3, 1, 2, 0]
    assert recording.layout()["extreme"][0][1] == "extreme: draw 3, failed at step 1"
    recording.close()
    views = traces.read_layout(tmp_path / "job.rrd")["views"]
    assert views["extreme: draw 1, return -6.0"] == "/extreme/episode/1/scene"
