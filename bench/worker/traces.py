"""Traces: evaluation episodes and training runs logged to rerun recordings (``.rrd``).

A job's evaluation recording, ``traces/<job>.rrd``, holds its traced episodes of every split, each under
``/<split>/episode/<draw>/`` on the ``step`` timeline (:class:`JobTrace`; a comparison, ``bench trace RUN
--compare A,B``, holds two splits' worst episodes of one job the same way, and a single re-run episode is
``/episode/0/``, :class:`EpisodeTrace`); in an episode:

- ``reward``, ``return``, ``action``; ``policy/mean``, ``policy/std`` (pre-tanh) for SAC-family
  agents; for CLAC and MIRL ``marginal/mean``, ``marginal/std``, ``information`` (at the action
  taken) and ``beta``;
- ``params/<name>`` (the factors) and ``physics/<name>`` (read back from the engine), static;
- ``scene/``: the robot's links as posed bodies (``scene/bodies/<link>``: a ``Transform3D`` per
  step and a static shape, the geom's own), the ground and the torso's path; for the N-chain its row
  of states with their hidden values and the agent's position.

A training recording, ``traces/<job>-training.rrd``, holds the learning curve and the agent's
logged quantities (losses, alpha or beta, information, marginal) at sparse steps. rerun-sdk is
pinned at 0.41 (``rr.set_time``, ``rr.Scalars``; ``rerun.chunk.RrdReader`` reads files back).
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

MAX_TRAINING_POINTS = 200  # logged quantities kept per training recording


def _rr() -> Any:
    import rerun as rr

    return rr


def _recording(path: Path, recording_id: str) -> Any:
    rr = _rr()
    import rerun.blueprint as rrb

    rec = rr.RecordingStream("capbench", recording_id=recording_id)
    rec.set_log_time_enabled(False)
    path.parent.mkdir(parents=True, exist_ok=True)
    rec.save(str(path))
    return rec, rrb


# --- scenes: the engine's state as posed shapes ------------------------------------------------


#: the mesh files rerun's ``Asset3D`` reads (a PyBullet mesh shape of another format is not drawn)
MESH_FORMATS = (".obj", ".stl", ".glb", ".gltf")


def mesh_file(name: bytes | str) -> str | None:
    """A PyBullet visual shape's mesh file (``getVisualShapeData``'s ``meshAssetFileName``) if it exists and rerun
    reads its format, else ``None``."""
    path = Path(name.decode() if isinstance(name, bytes) else name)
    return str(path) if path.suffix.lower() in MESH_FORMATS and path.is_file() else None


class BulletScene:
    """PyBullet: every link of the robot's bodies at its centre-of-mass frame, shaped from its visual shape."""

    def __init__(self, u: Any) -> None:
        self.p = u._p
        parts = u.robot.parts
        self.links: list[tuple[int, int]] = []
        self.names: dict[tuple[int, int], str] = {}
        for body in sorted({part.bodies[part.bodyIndex] for part in parts.values()}):
            base = self.p.getBodyInfo(body)[0].decode() or f"body{body}"
            self.links.append((body, -1))
            self.names[(body, -1)] = base
            for link in range(self.p.getNumJoints(body)):
                self.links.append((body, link))
                self.names[(body, link)] = self.p.getJointInfo(body, link)[12].decode()
        # the torso (Ant) or, for the pendulum, the tip of its upper pole
        self.torso = u.robot.robot_body if u.robot.robot_body is not None else parts["pole2"]

    def shapes(self) -> dict[str, tuple[str, tuple[float, ...]]]:
        out = {}
        for body in sorted({b for b, _ in self.links}):
            for shape in self.p.getVisualShapeData(body):
                key, kind, dims = (body, shape[1]), shape[2], shape[3]
                if key not in self.names:
                    continue
                if kind == self.p.GEOM_SPHERE:
                    out[self.names[key]] = ("sphere", (dims[0],))
                elif kind == self.p.GEOM_CAPSULE:
                    out[self.names[key]] = ("capsule", (dims[0], dims[1]))  # length, radius; along local z
                elif kind == self.p.GEOM_CYLINDER:
                    out[self.names[key]] = ("cylinder", (dims[0], dims[1]))
                elif kind == self.p.GEOM_BOX:
                    out[self.names[key]] = ("box", tuple(d / 2 for d in dims))
                elif kind == self.p.GEOM_MESH and (file := mesh_file(shape[4])) is not None:
                    out[self.names[key]] = ("asset", (file, tuple(dims)))  # its file, drawn at its scale
        return out

    def poses(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        out = {}
        for body, link in self.links:
            if link == -1:
                pos, orn = self.p.getBasePositionAndOrientation(body)
            else:
                pos, orn = self.p.getLinkState(body, link, computeForwardKinematics=True)[:2]  # CoM frame
            out[self.names[(body, link)]] = (np.array(pos), np.array(orn))  # quaternion xyzw
        return out

    def torso_position(self) -> np.ndarray:
        return np.array(self.torso.pose().xyz())


class MujocoScene:
    """MuJoCo: every geom but the floor at its world pose (``data.geom_xpos``, ``geom_xmat``)."""

    def __init__(self, u: Any) -> None:
        import mujoco

        self.mujoco, self.model, self.data = mujoco, u.model, u.data
        self.geoms = [g for g in range(self.model.ngeom) if self.model.geom_bodyid[g] != 0]
        self.names = {g: self.model.geom(g).name or f"geom_{g}" for g in self.geoms}
        bodies = {self.model.body(b).name: b for b in range(self.model.nbody)}
        # as in PyBullet: the Ant's torso, the upper pole (gymnasium names it pole2, dm_control pole_2)
        self.torso = bodies.get("torso", bodies.get("pole2", bodies.get("pole_2")))

    def shapes(self) -> dict[str, tuple[str, tuple[Any, ...]]]:
        """Each geom's own shape: sphere, capsule, cylinder, box, ellipsoid (its radii), or its mesh's
        vertices and faces in the geom's frame; a plane or height field as a thin box."""
        kinds = self.mujoco.mjtGeom
        out: dict[str, tuple[str, tuple[Any, ...]]] = {}
        for g in self.geoms:
            # an int: `np.int32 in (enum, ...)` compares the enum first, and pybind11's enum says no
            kind, size = int(self.model.geom_type[g]), self.model.geom_size[g]
            name = self.names[g]
            if kind == int(kinds.mjGEOM_SPHERE):
                out[name] = ("sphere", (float(size[0]),))
            elif kind == int(kinds.mjGEOM_ELLIPSOID):
                out[name] = ("ellipsoid", tuple(float(s) for s in size))
            elif kind == int(kinds.mjGEOM_CAPSULE):
                out[name] = ("capsule", (2 * float(size[1]), float(size[0])))
            elif kind == int(kinds.mjGEOM_CYLINDER):
                out[name] = ("cylinder", (2 * float(size[1]), float(size[0])))
            elif kind == int(kinds.mjGEOM_MESH) and (mesh := int(self.model.geom_dataid[g])) >= 0:
                first, count = self.model.mesh_vertadr[mesh], self.model.mesh_vertnum[mesh]
                face, faces = self.model.mesh_faceadr[mesh], self.model.mesh_facenum[mesh]
                vertices = self.model.mesh_vert[first : first + count].copy()
                out[name] = ("mesh", (vertices, self.model.mesh_face[face : face + faces].copy()))
            else:
                out[name] = ("box", tuple(max(float(s), 0.005) for s in size[:3]))
        return out

    def poses(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        out = {}
        quat = np.zeros(4)
        for g in self.geoms:
            self.mujoco.mju_mat2Quat(quat, self.data.geom_xmat[g])
            out[self.names[g]] = (self.data.geom_xpos[g].copy(), np.array([quat[1], quat[2], quat[3], quat[0]]))
        return out

    def torso_position(self) -> np.ndarray:
        return self.data.xpos[self.torso].copy()


def scene_of(env: Any) -> Any:
    u = env.unwrapped
    if hasattr(u, "_p") and hasattr(u, "robot"):
        return BulletScene(u)
    if hasattr(u, "model") and hasattr(u, "data"):
        return MujocoScene(u)
    return None


def _log_shapes(rec: Any, rr: Any, prefix: str, shapes: dict) -> None:
    for name, (kind, dims) in shapes.items():
        path = f"{prefix}/scene/bodies/{name}/shape"
        solid = rr.components.FillMode.Solid
        if kind in ("sphere", "ellipsoid"):
            radii = [dims[0]] * 3 if kind == "sphere" else list(dims)
            rec.log(path, rr.Ellipsoids3D(half_sizes=[radii], fill_mode=solid), static=True)
        elif kind == "capsule":
            length, radius = dims
            rec.log(
                path, rr.Capsules3D(lengths=[length], radii=[radius], translations=[[0, 0, -length / 2]]), static=True
            )
        elif kind == "cylinder":  # centred on its frame, along its z
            length, radius = dims
            rec.log(path, rr.Cylinders3D(lengths=[length], radii=[radius], fill_mode=solid), static=True)
        elif kind == "mesh":
            vertices, faces = dims
            rec.log(path, rr.Mesh3D(vertex_positions=vertices, triangle_indices=faces), static=True)
        elif kind == "asset":  # a mesh file (PyBullet), its bytes kept in the recording, scaled as the model says
            file, scale = dims
            rec.log(path, rr.Asset3D(path=file), rr.Transform3D(scale=list(scale)), static=True)
        else:
            rec.log(path, rr.Boxes3D(half_sizes=[list(dims)], fill_mode=solid), static=True)


# --- evaluation episodes -------------------------------------------------------------------------


class EpisodeTrace:
    """One recording of a job's traced evaluation episodes on one split; with ``layout=False`` the caller sends
    the blueprint (a comparison's, :func:`compare_blueprint`) and may put episodes under several roots
    (:meth:`start`'s ``root``)."""

    def __init__(self, path: Path, job_id: str, split: str, layout: bool = True) -> None:
        self.path = path
        self.rr = _rr()
        self.rec, rrb = _recording(path, f"{job_id}-{split}")
        self.root = ""
        if layout:
            self._default_layout(rrb)

    def _default_layout(self, rrb: Any) -> None:
        self.rec.send_blueprint(
            rrb.Blueprint(
                rrb.Horizontal(
                    rrb.Spatial3DView(name="scene", origin="/episode/0/scene"),
                    rrb.Vertical(
                        rrb.TimeSeriesView(
                            name="reward", origin="/episode/0", contents=["+ /episode/0/reward", "+ /episode/0/return"]
                        ),
                        rrb.TimeSeriesView(
                            name="policy",
                            origin="/episode/0",
                            contents=[
                                "+ /episode/0/action/**",
                                "+ /episode/0/policy/**",
                                "+ /episode/0/marginal/**",
                                "+ /episode/0/information",
                                "+ /episode/0/beta",
                            ],
                        ),
                    ),
                )
            )
        )

    def start(self, k: int, env: Any, info: dict[str, Any]) -> None:
        rr, rec, prefix = self.rr, self.rec, f"{self.root}episode/{k}"
        self.prefix, self.total, self.path_points = prefix, 0.0, []
        self.scalars: dict[str, tuple[list, list]] = {}
        self.poses: dict[str, tuple[list, list, list]] = {}
        self.agent_steps: list[int] = []
        self.agent_positions: list[list[float]] = []
        self.failure: tuple[int, str] | None = None
        for name, value in info["params"].items():
            rec.log(f"{prefix}/params/{name}", rr.Scalars(np.atleast_1d(value)), static=True)
        for name, value in info["physics"].items():
            rec.log(f"{prefix}/physics/{name}", rr.Scalars(np.atleast_1d(value)), static=True)
        self.scene = scene_of(env)
        if self.scene is not None:
            # the ground around the robot, sized to it (the viewer frames the whole scene: a 20 m floor under a
            # 1 m pendulum would leave it a speck); the Ant's walk may leave it, its torso path shows where
            reach = max(float(np.abs(pos).max()) for pos, _ in self.scene.poses().values())
            half = round(max(1.0, 2.0 * reach), 1)
            rec.log(f"{prefix}/scene", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)  # both engines: z up
            rec.log(
                f"{prefix}/scene/ground",
                rr.Boxes3D(half_sizes=[[half, half, 0.005]], centers=[[0, 0, -0.005]], colors=[[120, 120, 120]]),
                static=True,
            )
            _log_shapes(rec, rr, prefix, self.scene.shapes())
        elif hasattr(env.unwrapped, "hidden_values"):  # the N-chain: its row of states
            hidden = env.unwrapped.hidden_values
            rec.log(
                f"{prefix}/scene/states",
                rr.Points3D([[i, 0, 0] for i in range(len(hidden))], radii=0.2, labels=[f"h={h:.3f}" for h in hidden]),
                static=True,
            )
            rec.log(f"{prefix}/scene/hidden_values", rr.Scalars(np.asarray(hidden)), static=True)
            rec.log(f"{prefix}/scene/agent", rr.Points3D.from_fields(radii=[0.15], colors=[[220, 60, 60]]), static=True)
        self.step(0, env, None, None, None)

    def step(self, t: int, env: Any, action: Any, reward: float | None, stats: dict[str, Any] | None) -> None:
        """Buffer step ``t``; :meth:`end` sends the episode as columns (one call per entity, not per step)."""
        prefix = self.prefix
        if reward is not None:
            self.total += float(reward)
            self._scalar(f"{prefix}/reward", t, float(reward))
            self._scalar(f"{prefix}/return", t, self.total)
            self._scalar(f"{prefix}/action", t, action)
        for name, value in (stats or {}).items():
            self._scalar(f"{prefix}/{name}", t, value)
        if self.scene is not None:
            for name, (pos, quat) in self.scene.poses().items():
                steps, positions, quaternions = self.poses.setdefault(f"{prefix}/scene/bodies/{name}", ([], [], []))
                steps.append(t)
                positions.append(pos)
                quaternions.append(quat)
            self.path_points.append(self.scene.torso_position())
        elif hasattr(env.unwrapped, "state"):
            self.agent_steps.append(t)
            self.agent_positions.append([float(env.unwrapped.state), 0.0, 0.3])

    def fail(self, t: int, action: Any, reason: str, stats: dict[str, Any] | None) -> None:
        """The episode failed at step ``t`` (a non-finite action, or a return that stopped being finite):
        the attempted action (a non-finite value shows as a gap), the policy's statistics there, and the
        reason as an error message at ``episode/<k>/failure``: a failed episode's trace shows where it broke."""
        if action is not None:
            self._scalar(f"{self.prefix}/action", t, np.nan_to_num(np.asarray(action, float), nan=np.nan))
        for name, value in (stats or {}).items():
            self._scalar(f"{self.prefix}/{name}", t, value)
        self.failure = (t, reason)

    def _scalar(self, entity: str, t: int, value: Any) -> None:
        steps, values = self.scalars.setdefault(entity, ([], []))
        steps.append(t)
        values.append(np.atleast_1d(np.asarray(value, dtype=float)).ravel())

    def end(self) -> None:
        rr, rec = self.rr, self.rec
        for entity, (steps, values) in self.scalars.items():
            index = [rr.TimeColumn("step", sequence=steps)]
            flat = np.concatenate(values)
            rec.send_columns(
                entity, indexes=index, columns=rr.Scalars.columns(scalars=flat).partition([len(v) for v in values])
            )
        for entity, (steps, positions, quaternions) in self.poses.items():
            rec.send_columns(
                entity,
                indexes=[rr.TimeColumn("step", sequence=steps)],
                columns=rr.Transform3D.columns(translation=np.array(positions), quaternion=np.array(quaternions)),
            )
        if self.agent_steps:
            rec.send_columns(
                f"{self.prefix}/scene/agent",
                indexes=[rr.TimeColumn("step", sequence=self.agent_steps)],
                columns=rr.Points3D.columns(positions=np.array(self.agent_positions)).partition(
                    [1] * len(self.agent_steps)
                ),
            )
        if self.scene is not None and len(self.path_points) > 1:
            rec.log(f"{self.prefix}/scene/torso_path", rr.LineStrips3D([np.array(self.path_points)]))
        if self.failure is not None:
            t, reason = self.failure
            rec.set_time("step", sequence=t)
            rec.log(f"{self.prefix}/failure", rr.TextLog(reason, level=rr.TextLogLevel.ERROR))
            rec.reset_time()

    def returns(self, values: list[float]) -> None:
        """The final returns of the episodes under the current root, in their order, as a static bar chart."""
        self.rec.log(f"{self.root}returns", self.rr.BarChart(np.asarray(values, dtype=float)), static=True)

    def summary(self, k: int, values: dict[str, float]) -> None:
        """Episode ``k``'s summary (its return, its draw) under ``<root>summary/`` on the ``episode`` timeline: with
        that timeline chosen, the viewer plots them across the recording's episodes."""
        rr, rec = self.rr, self.rec
        rec.set_time("episode", sequence=k)
        for name, value in values.items():
            rec.log(f"{self.root}summary/{name}", rr.Scalars(float(value)))
        rec.reset_time()

    def close(self) -> None:
        self.rec.flush()
        self.rec.disconnect()


class JobTrace(EpisodeTrace):
    """A job's one evaluation recording, ``traces/<job>.rrd``: its traced episodes of every split, each split's
    under ``/<split>/episode/<draw>/`` (choose the split with :meth:`on`), laid out side by side when it closes
    (:func:`compare_blueprint`: a column per split, its worst traced episode's scene open, failed ones first
    and then the lowest return, the others in tabs beside it in that order)."""

    def __init__(self, path: Path, job_id: str, domain: str) -> None:
        super().__init__(path, job_id, "evaluation", layout=False)
        self.domain = domain
        self.shown: dict[str, dict[int, tuple[str, float]]] = {}  # split: {draw: (title, return; -inf failed)}

    def on(self, split: str) -> None:
        self.root, self.split = f"{split}/", split

    def start(self, k: int, env: Any, info: dict[str, Any]) -> None:
        super().start(k, env, info)
        self.k = k

    def end(self) -> None:
        super().end()
        ending = f"failed at step {self.failure[0]}" if self.failure else f"return {self.total:.1f}"
        worst = float("-inf") if self.failure else float(self.total)
        self.shown.setdefault(self.split, {})[self.k] = (f"{self.split}: draw {self.k}, {ending}", worst)

    def layout(self) -> dict[str, list[tuple[int, str]]]:
        """Per split its traced episodes' ``(draw, title)``, worst first (failed, then by return; ties by draw)."""
        return {
            split: [(k, title) for k, (title, _) in sorted(shown.items(), key=lambda item: (item[1][1], item[0]))]
            for split, shown in self.shown.items()
        }

    def close(self) -> None:
        if self.shown:
            self.rec.send_blueprint(compare_blueprint(self.layout(), self.domain))
        super().close()


def _eye(domain: str, scene: str) -> Any:
    """Where a comparison's 3D view looks from: beside a pendulum's rail, level with its poles; behind the Ant's
    torso, following it; the viewer's own framing elsewhere (the N-chain's row of states)."""
    import rerun.blueprint as rrb

    if domain.endswith("double_pendulum"):
        return rrb.EyeControls3D(position=[0.0, -3.2, 0.9], look_target=[0.0, 0.0, 0.6], eye_up=[0.0, 0.0, 1.0])
    if domain.endswith("/ant"):
        return rrb.EyeControls3D(
            position=[-3.0, -3.0, 2.5], look_target=[0.0, 0.0, 0.5], eye_up=[0.0, 0.0, 1.0],
            tracking_entity=f"{scene}/bodies/{'torso_geom' if domain.startswith('mujoco') else 'torso'}",
        )  # fmt: skip
    return None


def compare_blueprint(shown: dict[str, list[tuple[int, str]]], domain: str = "") -> Any:
    """The layout of a recording of several splits: ``{split: [(episode k, its title), ...]}`` side by side, one
    column per split. Each column opens on its first episode's 3D scene (a comparison's worst; the others in
    tabs beside it), over its episodes' returns along ``step`` and, where the recording has one, a bar chart
    of their final returns (``<split>/returns``, a comparison's)."""
    import rerun.blueprint as rrb

    columns = []
    for split, titles in shown.items():
        scenes = [
            rrb.Spatial3DView(name=title, origin=(at := f"/{split}/episode/{k}/scene"), eye_controls=_eye(domain, at))
            for k, title in titles
        ]
        returns = rrb.TimeSeriesView(
            name=f"{split}: return along the episode",
            origin=f"/{split}",
            contents=[f"+ /{split}/episode/{k}/return" for k, _ in titles],
        )
        bars = rrb.BarChartView(name=f"{split}: the episodes' returns, worst first", origin=f"/{split}/returns")
        columns.append(rrb.Vertical(rrb.Tabs(*scenes, active_tab=0), returns, bars, row_shares=[4, 2, 1], name=split))
    return rrb.Blueprint(
        rrb.Horizontal(*columns),
        rrb.TimePanel(timeline="step"),
        collapse_panels=False,
    )


def policy_stats(agent: Any, obs: Any) -> dict[str, Any]:
    """What the policy does in ``obs``: its pre-tanh mean and std and, for CLAC/MIRL, the information terms."""
    actor = getattr(agent, "actor", None)
    if actor is None or not hasattr(actor, "get_action_dist_params"):
        return {}
    import torch as th

    with th.no_grad():
        obs_tensor, _ = agent.policy.obs_to_tensor(obs)
        mean, log_std, _ = actor.get_action_dist_params(obs_tensor)
    stats = {"policy/mean": mean[0].numpy(), "policy/std": log_std.exp()[0].numpy()}
    marginal = getattr(agent, "marginal", None)
    if marginal is not None and marginal.started:
        from algos.information import information

        var = th.exp(2 * log_std)
        stats["marginal/mean"] = marginal.mean[0].numpy()  # the agent's one member
        stats["marginal/std"] = marginal.std[0].numpy()
        stats["information"] = float(information(mean, mean, var, marginal.mean, marginal.var)[0])
        stats["beta"] = float(agent.coefficient.value.item())
    return stats


# --- training -----------------------------------------------------------------------------------


def write_training(path: Path, job_id: str, curve: list, samples: list) -> None:
    rr = _rr()
    rec, rrb = _recording(path, f"{job_id}-training")
    rec.send_blueprint(
        rrb.Blueprint(
            rrb.Grid(
                rrb.TimeSeriesView(name="episode return", origin="/curve"),
                rrb.TimeSeriesView(name="agent", origin="/train"),
            )
        )
    )
    for t, episode_return, length in curve:
        rec.set_time("step", sequence=int(t))
        rec.log("curve/episode_return", rr.Scalars(float(episode_return)))
        rec.log("curve/episode_length", rr.Scalars(float(length)))
    for t, values in samples:
        rec.set_time("step", sequence=int(t))
        for name, value in values.items():
            rec.log(name, rr.Scalars(value))
    rec.flush()
    rec.disconnect()


# --- reading back --------------------------------------------------------------------------------


#: a recording's timelines and the key :func:`read` keeps each under
TIMELINES = {"step": "steps", "episode": "episodes"}


def read(path: Path) -> dict[str, dict[str, Any]]:
    """``{entity_path: {"static": {component: value}, "steps": {step: {component: value}}}}`` of a recording;
    an entity logged on the ``episode`` timeline (a comparison's summaries) has ``"episodes"`` beside them."""
    from rerun.chunk import RrdReader

    reader = RrdReader(str(path))
    (recording,) = reader.recordings()
    out: dict[str, dict[str, Any]] = defaultdict(
        lambda: {"static": {}, "steps": defaultdict(dict), "episodes": defaultdict(dict)}
    )
    for chunk in reader.stream(store=recording):
        batch = chunk.to_record_batch()
        names = [n for n in batch.schema.names if ":" in n and not n.startswith("rerun.")]
        timeline = next((t for t in TIMELINES if t in batch.schema.names), None)
        times = batch.column(timeline).to_pylist() if timeline else None
        for name in names:
            values = batch.column(name).to_pylist()
            for i, value in enumerate(values):
                if value is None:
                    continue
                if times is None:
                    out[chunk.entity_path]["static"][name] = value
                else:
                    out[chunk.entity_path][TIMELINES[timeline]][times[i]][name] = value
    return {
        k: {"static": v["static"], "steps": dict(v["steps"])} | ({"episodes": dict(e)} if (e := v["episodes"]) else {})
        for k, v in out.items()
    }


def read_layout(path: Path) -> dict[str, Any]:
    """A recording's blueprint read back: ``{"views": {view name: its origin}, "containers": [names]}``."""
    from rerun.chunk import RrdReader

    reader = RrdReader(str(path))
    views: dict[str, str] = {}
    containers: list[str] = []
    for store in reader.blueprints():
        for chunk in reader.stream(store=store):
            batch = chunk.to_record_batch()
            columns = {n.split(":")[-1]: batch.column(n).to_pylist() for n in batch.schema.names if ":" in n}
            for i, name in enumerate(columns.get("display_name", [])):
                if name and chunk.entity_path.startswith("/view/"):
                    views[name[0]] = (columns.get("space_origin") or [[""]] * (i + 1))[i][0]
                elif name and chunk.entity_path.startswith("/container/"):
                    containers.append(name[0])
    return {"views": views, "containers": containers}
