"""``vp2/MetaWorld-*-v0``: Meta-World v3 push and button-press tasks behind the VP² interface; ``mw/<task>-v3``:
every Meta-World v3 task the same way, for the pretraining corpus.

Meta-World's own env class builds the scene, places objects and goals (``reset_model``) and judges success
(``evaluate_state``); this module steps the physics exactly as Meta-World's ``step`` does (bit-identical, see the
tests), with an action repeat of 10, and renders from one fixed free camera a copy of the model whose visual meshes
are simplified. The seed of ``reset(seed=)`` alone fixes an episode.

Invariants: success is Meta-World's own criterion; the state round trip restores everything a reset decides. What
differs from running Meta-World directly, and why: docs/decisions/metaworld.md.
"""
from __future__ import annotations

import copy
from dataclasses import dataclass, field

import mujoco
import numpy as np
from metaworld.env_dict import ALL_V3_ENVIRONMENTS

from sim_envs.base import (VP2Env, check_state_size, get_physics_state, physics_state_size,
                           set_physics_state)
from sim_envs.render import FreeCamera, RenderConfig, Renderer


@dataclass(frozen=True)
class TaskSpec:
    """What differs between the tasks: how success is measured and which model element Meta-World's reset moves."""

    success_distance_m: float  # Meta-World's threshold on its obj_to_target (copied from each evaluate_state)
    object_joint: str  # the puck's free joint (its position is read) or the button's slide joint (its displacement)
    moved_element: tuple[str, str]  # ("site" | "body", name) whose model position reset_model writes


TASKS: dict[str, TaskSpec] = {
    "push-v3": TaskSpec(0.05, "objjoint", ("site", "goal")),
    "push-wall-v3": TaskSpec(0.07, "objjoint", ("site", "goal")),
    "button-press-v3": TaskSpec(0.02, "btnbox_joint", ("body", "box")),
    "button-press-topdown-v3": TaskSpec(0.024, "btnbox_joint", ("body", "box")),
    "button-press-wall-v3": TaskSpec(0.03, "btnbox_joint", ("body", "box")),
}

CORPUS_TASKS = tuple(task for task in ALL_V3_ENVIRONMENTS if task not in TASKS)
HAND_QUAT = np.array([1.0, 0.0, 1.0, 0.0])  # Meta-World holds the hand's mocap at this orientation
OBSERVATION_STATE_DIM = 10


@dataclass(frozen=True)
class MetaWorldConfig:
    action_repeat: int = 10  # Meta-World steps per env step
    render_mesh_grid_m: float | None = 0.005  # vertex-merging grid for the rendered meshes; None draws them as loaded
    render: RenderConfig = field(
        default_factory=lambda: RenderConfig(camera=FreeCamera(distance=1.2, azimuth=170.0, elevation=-35.0,
                                                               lookat=(0.0, 0.66, 0.16)))
    )


def check_task(task: str) -> TaskSpec | None:
    """The benchmark task's spec, None for a corpus task."""
    if task not in ALL_V3_ENVIRONMENTS:
        raise ValueError(f"unknown Meta-World task {task!r}; valid choices: {', '.join(TASKS)} (benchmark), "
                         f"{', '.join(CORPUS_TASKS)} (corpus)")
    return TASKS.get(task)


# One piece of what Meta-World's reset decides beyond the physics: ("attr", env attribute) or ("body" | "site", name)
ResetEntry = tuple[str, str]
_PROBE_SEEDS = (1, 2)


def _numeric_attributes(metaworld) -> dict[str, np.ndarray]:
    """The env's float/int scalar and array attributes (its generator's bookkeeping aside), as arrays."""
    found = {}
    for name, value in vars(metaworld).items():
        if isinstance(value, bool) or name.startswith("_np_random"):
            continue
        if isinstance(value, (int, float, np.integer, np.floating)) or (
                isinstance(value, np.ndarray) and value.dtype.kind in "fi"):
            found[name] = np.array(value, dtype=np.float64)
    return found


def merge_vertices_on_grid(vertices: np.ndarray, faces: np.ndarray, grid_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Vertex clustering: every vertex moves to the first vertex of its grid cell; collapsed and repeated faces go.

    Returns the indices of the kept faces and their new vertex triples (indices into the unchanged vertex array).
    """
    cells = np.floor(vertices / grid_m).astype(np.int64)
    _, first_in_cell, cell_of_vertex = np.unique(cells, axis=0, return_index=True, return_inverse=True)
    merged = first_in_cell[cell_of_vertex.ravel()][faces]  # (F, 3)
    kept = np.flatnonzero((merged[:, 0] != merged[:, 1]) & (merged[:, 1] != merged[:, 2])
                          & (merged[:, 0] != merged[:, 2]))
    _, first_copy = np.unique(np.sort(merged[kept], axis=1), axis=0, return_index=True)
    kept = kept[np.sort(first_copy)]
    return kept, merged[kept]


def simplified_visual_model(model: mujoco.MjModel, grid_m: float, min_faces: int = 500) -> mujoco.MjModel:
    """A copy of ``model`` whose meshes of ``min_faces`` or more triangles are vertex-clustered, for rendering only.

    The GL context uploads each mesh's first ``mesh_facenum`` faces, so the kept faces are written to the front of the
    mesh's face block (with their normal and texture-coordinate indices) and the count is lowered.
    """
    model = copy.copy(model)
    for mesh in range(model.nmesh):
        face_count, face_start = model.mesh_facenum[mesh], model.mesh_faceadr[mesh]
        if face_count < min_faces:
            continue
        block = slice(face_start, face_start + face_count)
        vertex_start = model.mesh_vertadr[mesh]
        vertices = model.mesh_vert[vertex_start:vertex_start + model.mesh_vertnum[mesh]]
        kept, faces = merge_vertices_on_grid(vertices, model.mesh_face[block], grid_m)
        front = slice(face_start, face_start + len(kept))
        normals = model.mesh_facenormal[block][kept]
        model.mesh_face[front], model.mesh_facenormal[front] = faces, normals
        if model.mesh_texcoordadr[mesh] >= 0:
            model.mesh_facetexcoord[front] = model.mesh_facetexcoord[block][kept]
        model.mesh_facenum[mesh] = len(kept)
    return model


class MetaWorldEnv(VP2Env):
    """Sawyer arm, hand position control through a mocap weld, one Meta-World v3 task (benchmark or corpus)."""

    def __init__(self, task: str, config: MetaWorldConfig | None = None, render_mode: str | None = "rgb_array"):
        self.task = task
        self.task_spec = check_task(task)
        self.config = config or MetaWorldConfig()
        if self.config.action_repeat < 1:
            raise ValueError(f"action_repeat must be at least 1, got {self.config.action_repeat}")
        self.metaworld = ALL_V3_ENVIRONMENTS[task]()  # render_mode None: Meta-World never makes a GL context
        # Its env_dict constructors unfreeze the rand vec and mark the task set (evaluate_state needs no Task object);
        # its seeded_rand_vec switch draws that vector from np_random (ours, set on reset), not the global np.random.
        self.metaworld._freeze_rand_vec = False
        self.metaworld.seeded_rand_vec = True
        self.metaworld._set_task_called = True
        self.model, self.data = self.metaworld.model, self.metaworld.data
        super().__init__(action_dim=4, state_dim=OBSERVATION_STATE_DIM, render_mode=render_mode)
        self._body_pos_at_load, self._site_pos_at_load = self.model.body_pos.copy(), self.model.site_pos.copy()
        self._mocap_id = self.model.body_mocapid[self.model.body("mocap").id]
        if self.task_spec is not None:
            joint = self.model.joint(self.task_spec.object_joint)
            width = 3 if self.model.jnt_type[joint.id] == mujoco.mjtJoint.mjJNT_FREE else 1  # free: position of 7
            self._object_qpos = slice(int(joint.qposadr[0]), int(joint.qposadr[0]) + width)
            # target (3), object start (3), moved element position (3), rand vec: the layout task files hold
            self.reset_entries: tuple[ResetEntry, ...] = (
                ("attr", "_target_pos"), ("attr", "obj_init_pos"), self.task_spec.moved_element,
                ("attr", "_last_rand_vec"))
        else:
            self.reset_entries = self._probe_reset_entries()
        render_model = self.model if self.config.render_mesh_grid_m is None else simplified_visual_model(
            self.model, self.config.render_mesh_grid_m)
        self._renderer = Renderer(render_model, self.config.render)
        self._reset_task(np.random.default_rng(0))  # so that set_state, score and success work before any reset
        self._entry_templates = [self._read_entry(entry) for entry in self.reset_entries]  # types and shapes
        self._physics_size = physics_state_size(self.model)
        self._state_size = self._physics_size + sum(np.size(value) for value in self._entry_templates)

    # --- simulator readouts ---------------------------------------------------------------------------------------
    def _reset_task(self, rng: np.random.Generator) -> None:
        """Meta-World's own reset (the hand settles for 50 of its steps, then object and goal are placed), from rng."""
        # The reset writes body and site positions; put them back so it does not depend on the previous episode.
        self.model.body_pos[:], self.model.site_pos[:] = self._body_pos_at_load, self._site_pos_at_load
        self.metaworld.np_random = rng
        mujoco.mj_resetData(self.model, self.data)
        self.metaworld.reset_model()
        self.data.time = 0.0
        mujoco.mj_forward(self.model, self.data)

    def _probe_reset_entries(self) -> tuple[ResetEntry, ...]:
        """What a corpus task's reset decides from its generator: what differs between two seeded resets.

        Generic over the 50 tasks (no per-task table): env attributes (goal, object starts, init distances used by
        evaluate_state, ...) by name, then body and site positions in model order. Attributes that a step changes
        are left out: some of Meta-World's "initial" pad positions are views of live simulator data, so they follow
        the physics state already.
        """
        attributes, bodies, sites = [], [], []
        for seed in _PROBE_SEEDS:
            self._reset_task(np.random.default_rng(seed))
            attributes.append(_numeric_attributes(self.metaworld))
            bodies.append(self.model.body_pos.copy())
            sites.append(self.model.site_pos.copy())
        self._apply_action(np.full(4, 0.5))
        first, second, stepped = *attributes, _numeric_attributes(self.metaworld)

        def differ(one: dict, other: dict, name: str) -> bool:
            return one[name].shape != other[name].shape or not np.array_equal(one[name], other[name])

        changed = sorted(name for name in first if name in second and differ(first, second, name)
                         and not differ(second, stepped, name))
        moved_bodies = np.flatnonzero((bodies[0] != bodies[1]).any(axis=1))
        moved_sites = np.flatnonzero((sites[0] != sites[1]).any(axis=1))
        return (*(("attr", name) for name in changed), *(("body", self.model.body(i).name) for i in moved_bodies),
                *(("site", self.model.site(i).name) for i in moved_sites))

    def _read_entry(self, entry: ResetEntry):
        kind, name = entry
        if kind == "attr":
            value = getattr(self.metaworld, name)
            return value.copy() if isinstance(value, np.ndarray) else value
        return (self.model.body(name).pos if kind == "body" else self.model.site(name).pos).copy()

    def _write_entry(self, entry: ResetEntry, template, values: np.ndarray) -> None:
        """Writes a slice of a saved state back, as the type and shape the attribute had after a reset."""
        kind, name = entry
        if kind == "body":
            self.model.body(name).pos = values
        elif kind == "site":
            self.model.site(name).pos = values
        elif isinstance(template, np.ndarray):
            setattr(self.metaworld, name, values.reshape(template.shape).astype(template.dtype))
        else:
            setattr(self.metaworld, name, type(template)(values[0]))

    def _apply_action(self, action: np.ndarray) -> None:
        """Meta-World's ``step`` physics, ``action_repeat`` times: move the mocap target, set the fingers, 5 steps.

        Its ``step`` ends with ``mj_forward``, which also replaces the solver's warm start, so we call it too: the
        trajectory is then Meta-World's to the last bit, and readouts and frames describe the state after the action.
        """
        mw, model, data = self.metaworld, self.model, self.data
        delta = action[:3] * mw.action_scale
        for _ in range(self.config.action_repeat):
            target = data.mocap_pos[self._mocap_id] + delta
            data.mocap_pos[self._mocap_id] = np.clip(target, mw.mocap_low, mw.mocap_high)
            data.mocap_quat[self._mocap_id] = HAND_QUAT
            data.ctrl[:] = (action[3], -action[3])
            mujoco.mj_step(model, data, nstep=mw.frame_skip)
            mujoco.mj_forward(model, data)

    def _render_frame(self) -> np.ndarray:
        return self._renderer.render(self.data)

    def _observation_state(self) -> np.ndarray:
        """Hand position (3), gripper opening in [0, 1] (1), object position (3: puck, or button tip), goal (3)."""
        return np.concatenate([self.metaworld._get_curr_obs_combined_no_goal()[:7], self.metaworld._target_pos])

    def metaworld_observation(self) -> np.ndarray:
        """Meta-World's 39-D observation with the goal visible, as its scripted expert policies read it."""
        current = self.metaworld._get_curr_obs_combined_no_goal()
        return np.concatenate([current, current, self.metaworld._target_pos])

    def get_state(self) -> np.ndarray:
        """Physics, then what Meta-World's reset decided (``reset_entries``; for the benchmark tasks: target, object
        start, moved element position, rand vec)."""
        decided = [np.asarray(self._read_entry(entry), dtype=np.float64).ravel() for entry in self.reset_entries]
        return np.concatenate([get_physics_state(self.model, self.data), *decided]).astype(np.float64)

    def set_state(self, state: np.ndarray) -> None:
        state = check_state_size(state, self._state_size, f"MetaWorld {self.task}")
        start = self._physics_size
        for entry, template in zip(self.reset_entries, self._entry_templates):
            size = np.size(template)
            self._write_entry(entry, template, state[start:start + size].copy())
            start += size
        set_physics_state(self.model, self.data, state[:self._physics_size])  # restores the warm start too
        self._frame = None

    # --- task logic -----------------------------------------------------------------------------------------------
    def _metaworld_info(self) -> dict:
        """Meta-World's ``evaluate_state`` on its observation of the current state, as its ``step`` computes it."""
        mw = self.metaworld
        space = mw.sawyer_observation_space
        observation = np.clip(self.metaworld_observation(), space.low, space.high)
        return mw.evaluate_state(observation, np.zeros(4))[1]

    def _require_benchmark_task(self, what: str) -> None:
        if self.task_spec is None:
            raise ValueError(f"{what} is defined for the benchmark tasks ({', '.join(TASKS)}) only; corpus task "
                             f"{self.task} has Meta-World's own success and score (call them without a goal state)")

    def object_position(self, state: np.ndarray | None = None) -> np.ndarray:
        """The puck's position (3) or the button joint's displacement (1), of the simulation or of a saved state."""
        self._require_benchmark_task("object_position")
        qpos = self.data.qpos if state is None else state[1:1 + self.model.nq]  # the state vector starts with time
        return qpos[self._object_qpos].copy()

    def score(self, goal_state: np.ndarray | None = None) -> float:
        """Metres left to go, never negative.

        Without a goal state: Meta-World's obj_to_target (puck to its goal, or the button tip's distance along its
        travel to Meta-World's target, the hole site). With one: the 3-D distance between the puck and the goal
        state's puck, or the difference between the button joint's displacement and the goal state's.
        """
        if goal_state is None:
            return float(self._metaworld_info()["obj_to_target"])
        self._require_benchmark_task("a goal-state score")
        goal = check_state_size(goal_state, self._state_size, f"MetaWorld {self.task}")
        return float(np.linalg.norm(self.object_position() - self.object_position(goal)))

    def success(self, goal_state: np.ndarray | None = None) -> bool:
        """Meta-World's criterion (``evaluate_state``'s info['success']); against a goal state, its threshold."""
        if goal_state is None:
            return bool(self._metaworld_info()["success"])
        self._require_benchmark_task("goal-state success")
        return self.score(goal_state) <= self.task_spec.success_distance_m

    def close(self) -> None:
        if getattr(self, "_renderer", None) is not None:
            self._renderer.close()
            self._renderer = None
        self.metaworld.close()
