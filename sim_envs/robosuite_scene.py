"""The robosuite tabletop push scene, composed from robosuite 1.5's own models and compiled to a plain MjModel.

robosuite builds the scene (Panda on its mount, the table arena, the four primitive objects); we then drive it
without robosuite's env loop, which is what makes it fast:
- the hand follows a mocap target through a weld (position control of the end effector, as OSC_POSITION does), so no
  controller runs in Python between physics steps;
- no air drag (robosuite's default fluid model costs half of every physics step);
- only the hand, fingers, objects and table collide (the arm links sweep above the objects in every push);
- the robot is drawn with its coarse collision hulls instead of its 350k-vertex visual meshes, which alone cost
  ~20 ms a frame on a software rasteriser and are invisible detail at 64×64.
"""
from __future__ import annotations

import contextlib
import logging
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import mujoco
import numpy as np

TABLE_SIZE = (0.8, 0.8, 0.05)
TABLE_TOP_Z = 0.8
RENDER_GROUP = 1  # geoms drawn in observations
HIDDEN_GROUP = 4  # geoms never drawn

# name, robosuite object kind, robosuite size argument (half-extents / radius, half-height) as the protocol lists
# them, horizontal radius (for non-overlapping placement)
PUSH_OBJECTS = (
    ("cube", "box", (0.06, 0.06, 0.06), 0.085),
    ("small_cube", "box", (0.04, 0.04, 0.04), 0.057),
    ("cylinder", "cylinder", (0.06, 0.06), 0.06),
    ("ball", "ball", (0.07,), 0.07),
)
# 13 textures from robosuite's asset folder, one drawn per object per episode (v1, and v2 with textures="stock").
TEXTURES = (
    "red-wood", "blue-wood", "green-wood", "dark-wood", "light-wood", "brass-ambra", "ceramic", "clay",
    "gray-felt", "pink-plaster", "yellow-plaster", "steel-brushed", "wood-tiles",
)
# The fork's own 13 (its PUSHCENTER_TEXTURES, the "train" set its PushCenterMulti draws from, in that order):
# s-tian/robosuite branch perceptual_metrics, MIT licence, area-downsampled to 256×256 and shipped in
# sim_envs/assets/push_center_textures (the renders at 64×64 do not see the difference: benchmarks/push_textures.py).
VP2_TEXTURES = (
    "can", "tiles0", "tiles1", "tiles2", "tiles3", "tiles4", "xmas-ornament", "painted-plaster", "rocks", "chip",
    "fabric", "fabric2", "candy",
)
VP2_TEXTURE_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "assets", "push_center_textures")
TEXTURE_SETS = ("vp2", "stock")  # v2's object textures: the fork's, or robosuite's stock images (task set 5)


@dataclass(frozen=True)
class PushObject:
    name: str
    kind: str  # robosuite primitive: box, cylinder, ball
    size: tuple[float, ...]  # robosuite's size argument: half-extents, or radius (and half-height)
    density: float
    friction: tuple[float, float, float]


# VP²'s PushCenterMulti as its fork's final version builds it (s-tian/robosuite, perceptual_metrics, "Version for 50k
# dataset collection"): the weightless densities of its first two commits were set back to 1000 before any scripted
# data was collected (docs/decisions: robosuite push parity).
PUSH_CENTER_MULTI = tuple(PushObject(name, kind, size, 1000.0, (0.7, 0.005, 0.0001)) for name, kind, size, _ in (
    ("cube", "box", (0.06, 0.06, 0.06), None),
    ("small_cube", "box", (0.04, 0.04, 0.04), None),
    ("cylinder", "cylinder", (0.06, 0.06), None),
    ("ball", "ball", (0.07,), None),
))
VP2_CAMERA = "agentview_shift_2"  # the fork's table arena camera that VP² renders at 256×256
VP2_CAMERA_POSE = {"pos": "0.6758858572576728 -4.760939554065248e-08 1.251269639768581",
                   "quat": "0.6325998902320862 0.31593844294548035 0.31593817472457886 0.6326003670692444"}


def vp2_camera_element() -> ET.Element:
    return ET.Element("camera", mode="fixed", name=VP2_CAMERA, **VP2_CAMERA_POSE)


ROBOT_INIT_QPOS = np.array([0.0, np.pi / 16.0, 0.0, -np.pi / 2.0 - np.pi / 3.0, 0.0, np.pi - 0.2, np.pi / 4])
CAMERA_NAME = "vp2_front"
CAMERA_XYAXES = "0 1 0 -0.469 0 0.883"  # looking along (-0.883, 0, -0.469): towards (0.02, 0, 0.88) from (1.0, 0, 1.4)


@dataclass
class PushScene:
    model: mujoco.MjModel
    arm_qpos_addresses: np.ndarray  # (7,)
    finger_actuators: np.ndarray  # (2,)
    object_qpos_addresses: np.ndarray  # (4,) start of each free joint's 7 qpos
    object_visual_geoms: np.ndarray  # (4,) the textured geom of each object
    texture_material_ids: np.ndarray  # (13,)
    mocap_id: int
    eef_body_id: int


@contextlib.contextmanager
def quiet_robosuite_import():
    """robosuite warns about optional extras (macros file, robosuite_models, mink) we never use, and logs each reset."""
    logging.disable(logging.WARNING)
    try:
        yield
    finally:
        logging.disable(logging.NOTSET)


def _robosuite_task_xml() -> str:
    with quiet_robosuite_import():
        import robosuite  # noqa: F401
    from robosuite.models.arenas import TableArena
    from robosuite.models.bases import robot_base_factory
    from robosuite.models.grippers import gripper_factory
    from robosuite.models.objects import BallObject, BoxObject, CylinderObject
    from robosuite.models.robots import Panda
    from robosuite.models.tasks import ManipulationTask

    robot = Panda()
    robot.add_base(base=robot_base_factory(robot.default_base, idn=0))
    robot.add_gripper(gripper_factory("PandaGripper", idn=0), robot.eef_name["right"])
    robot.set_base_xpos(robot.base_xpos_offset["table"](TABLE_SIZE[0]))
    arena = TableArena(table_full_size=TABLE_SIZE, table_offset=(0, 0, TABLE_TOP_Z))
    arena.set_origin([0, 0, 0])
    kinds = {"box": BoxObject, "cylinder": CylinderObject, "ball": BallObject}
    objects = [kinds[kind](name=name, size=list(size), rgba=[1, 1, 1, 1]) for name, kind, size, _ in PUSH_OBJECTS]
    return ManipulationTask(mujoco_arena=arena, mujoco_robots=[robot], mujoco_objects=objects).get_xml()


def texture_files(texture_set: str = "stock") -> list[str]:
    """The 13 object texture images of a set, in the order resets draw them."""
    if texture_set not in TEXTURE_SETS:
        raise ValueError(f"textures: unknown {texture_set!r}; valid choices: {', '.join(TEXTURE_SETS)}")
    if texture_set == "vp2":
        return [os.path.join(VP2_TEXTURE_DIR, f"{name}.png") for name in VP2_TEXTURES]
    import robosuite

    stock = os.path.join(os.path.dirname(robosuite.__file__), "models", "assets", "textures")
    return [os.path.join(stock, f"{name}.png") for name in TEXTURES]


def _add_texture_materials(root: ET.Element, texture_set: str = "stock") -> None:
    """One material per object texture, which resets assign to the objects. Both sets have 13 images, so a state's
    material ids mean the same slots under either."""
    asset = root.find("asset")
    for slot, path in enumerate(texture_files(texture_set)):
        ET.SubElement(asset, "texture", name=f"vp2_tex_{slot}", type="cube", file=path)
        ET.SubElement(asset, "material", name=f"vp2_mat_{slot}", texture=f"vp2_tex_{slot}", texrepeat="1 1",
                      specular="0.4", shininess="0.1")


def _add_scene_elements(xml: str) -> str:
    root = ET.fromstring(xml)
    _add_texture_materials(root)
    worldbody = root.find("worldbody")
    ET.SubElement(worldbody, "body", name="eef_target", mocap="true", pos="0 0 1")
    # Front-top view of the table and the arm: from (1.0, 0, 1.4) towards (0.02, 0, 0.88), the hand stays in view
    # over the whole workspace (v0's closer camera, 0.6 0 1.3, lost the hand above ~0.9 m, the reset pose included,
    # and the oracle planner learned to hide the arm there to lower its pixel cost).
    ET.SubElement(worldbody, "camera", name=CAMERA_NAME, mode="fixed", pos="1.0 0 1.4",
                  xyaxes=CAMERA_XYAXES, fovy="45")
    equality = root.find("equality")
    if equality is None:
        equality = ET.SubElement(root, "equality")
    ET.SubElement(equality, "weld", name="eef_weld", body1="eef_target", body2="gripper0_eef",
                  relpose="0 0 0 1 0 0 0", solref="0.02 1", solimp="0.9 0.95 0.001")
    contact = root.find("contact")
    if contact is None:
        contact = ET.SubElement(root, "contact")
    ET.SubElement(contact, "exclude", body1="gripper0_leftfinger", body2="gripper0_rightfinger")
    return ET.tostring(root, encoding="unicode")


def draw_robot_with_collision_hulls(model: mujoco.MjModel, visual_colors: bool = False) -> None:
    """Show the robot's coarse collision geoms (group RENDER_GROUP) in place of its heavy visual meshes: dark hand and
    fingers on a light arm (v1), or, with ``visual_colors``, each body's visual colour (robosuite's: a white hand,
    grey fingers, a dark mount), which is what VP²'s renders show."""
    robot = ("robot0_", "gripper0_", "fixed_mount0_", "mount0_")
    visual_color: dict[int, np.ndarray] = {}
    for geom in range(model.ngeom):
        body = int(model.geom_bodyid[geom])
        if model.body(body).name.startswith(robot) and model.geom_group[geom] != 0:
            material = model.geom_matid[geom]
            visual_color.setdefault(body, []).append(model.mat_rgba[material] if material >= 0 else model.geom_rgba[geom])
    for geom in range(model.ngeom):
        body = int(model.geom_bodyid[geom])
        if not model.body(body).name.startswith(robot):
            continue
        collision = model.geom_group[geom] == 0
        model.geom_group[geom] = RENDER_GROUP if collision else HIDDEN_GROUP
        if collision:
            name = model.geom(geom).name
            dark = "finger" in name or "hand" in name
            model.geom_rgba[geom] = (0.25, 0.25, 0.27, 1.0) if dark else (0.92, 0.92, 0.92, 1.0)
            if visual_colors and body in visual_color:
                model.geom_rgba[geom] = np.mean(visual_color[body], axis=0)
            model.geom_matid[geom] = -1


def build_push_scene(physics_timestep: float) -> PushScene:
    model = mujoco.MjModel.from_xml_string(_add_scene_elements(_robosuite_task_xml()))
    model.opt.timestep = physics_timestep
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    model.opt.density = model.opt.viscosity = 0.0  # robosuite's air drag: half the step time, nothing visible
    for body in range(model.nbody):
        if model.body(body).name.startswith(("robot0_", "gripper0_")):
            model.body_gravcomp[body] = 1.0  # the weld positions the hand; the arm should not sag under gravity
    for geom in range(model.ngeom):
        name = model.geom(geom).name
        if name.startswith("robot0_link") and name.endswith("_collision"):
            model.geom_contype[geom] = model.geom_conaffinity[geom] = 0  # the arm never touches the objects
    draw_robot_with_collision_hulls(model)
    arm_joints = [model.joint(f"robot0_joint{i}") for i in range(1, 8)]
    objects = [model.joint(f"{name}_joint0").qposadr[0] for name, *_ in PUSH_OBJECTS]
    visual_geoms = [model.geom(f"{name}_g0_vis").id for name, *_ in PUSH_OBJECTS]
    return PushScene(
        model=model,
        arm_qpos_addresses=np.array([joint.qposadr[0] for joint in arm_joints]),
        finger_actuators=np.array([model.actuator(f"gripper0_gripper_finger_joint{i}").id for i in (1, 2)]),
        object_qpos_addresses=np.array(objects),
        object_visual_geoms=np.array(visual_geoms),
        texture_material_ids=np.array([model.material(f"vp2_mat_{slot}").id for slot in range(len(TEXTURES))]),
        mocap_id=int(model.body("eef_target").mocapid[0]),
        eef_body_id=model.body("gripper0_eef").id,
    )


# --- vp2/RobosuitePush-v2: PushCenterMulti as VP² builds it, driven by an operational-space controller in MuJoCo ------
OSC_GOAL_BODY = "osc_goal"  # a mocap body at the controller's goal pose; the actuators pull the grip site to it
GRIP_SITE = "gripper0_right_grip_site"
OSC_ACTUATORS = tuple(f"osc_{axis}" for axis in ("x", "y", "z", "rx", "ry", "rz"))


@dataclass
class PushCenterScene:
    model: mujoco.MjModel
    arm_dofs: np.ndarray  # (7,) dof (= qvel) addresses of the arm joints
    arm_qpos_addresses: np.ndarray  # (7,)
    finger_actuators: np.ndarray  # (2,)
    object_qpos_addresses: np.ndarray  # (4,)
    object_visual_geoms: np.ndarray  # (4,)
    texture_material_ids: np.ndarray  # (13,)
    osc_actuators: np.ndarray  # (6,) translation x3, rotation x3
    goal_mocap_id: int
    grip_site_id: int


def _push_center_task_xml() -> str:
    """The scene robosuite composes for the fork's PushCenterMulti, with robosuite's env naming (gripper0_right_)."""
    with quiet_robosuite_import():
        import robosuite  # noqa: F401
    from robosuite.models.arenas import TableArena
    from robosuite.models.bases import robot_base_factory
    from robosuite.models.grippers import gripper_factory
    from robosuite.models.objects import BallObject, BoxObject, CylinderObject
    from robosuite.models.robots import Panda
    from robosuite.models.tasks import ManipulationTask

    robot = Panda()
    robot.add_base(base=robot_base_factory(robot.default_base, idn=0))
    robot.add_gripper(gripper_factory("PandaGripper", idn="0_right"), robot.eef_name["right"])
    robot.set_base_xpos(robot.base_xpos_offset["table"](TABLE_SIZE[0]))
    arena = TableArena(table_full_size=TABLE_SIZE, table_friction=(1.0, 5e-3, 1e-4), table_offset=(0, 0, TABLE_TOP_Z))
    arena.set_origin([0, 0, 0])
    arena.worldbody.append(vp2_camera_element())
    kinds = {"box": BoxObject, "cylinder": CylinderObject, "ball": BallObject}
    objects = [kinds[o.kind](name=o.name, size=list(o.size), density=o.density, friction=list(o.friction),
                             rgba=[1, 1, 1, 1]) for o in PUSH_CENTER_MULTI]
    return ManipulationTask(mujoco_arena=arena, mujoco_robots=[robot], mujoco_objects=objects).get_xml()


def _add_osc_elements(xml: str, texture_set: str) -> str:
    root = ET.fromstring(xml)
    _add_texture_materials(root, texture_set)
    for body in root.iter("body"):  # robosuite's OSC adds the gravity torques (qfrc_bias) to its output; set before
        if body.get("name", "").startswith(("robot0_", "gripper0_")):  # compiling, or MuJoCo skips gravcomp
            body.set("gravcomp", "1")
    goal = ET.SubElement(root.find("worldbody"), "body", name=OSC_GOAL_BODY, mocap="true", pos="0 0 1")
    ET.SubElement(goal, "site", name="osc_goal_site", size="0.001", rgba="0 0 0 0", group=str(HIDDEN_GROUP))
    actuator = root.find("actuator")
    for i, name in enumerate(OSC_ACTUATORS):
        gear = ["0"] * 6
        gear[i] = "1"
        # gains are set per action from the arm's operational-space inertia (RobosuitePushV2Env._set_osc_gains)
        ET.SubElement(actuator, "general", name=name, site=GRIP_SITE, refsite="osc_goal_site", gear=" ".join(gear),
                      gaintype="fixed", biastype="affine", gainprm="0", biasprm="0 0 0", ctrllimited="false")
    return ET.tostring(root, encoding="unicode")


def build_push_center_scene(physics_timestep: float, arm_collisions: bool, textures: str = "vp2") -> PushCenterScene:
    model = mujoco.MjModel.from_xml_string(_add_osc_elements(_push_center_task_xml(), textures))
    model.opt.timestep = physics_timestep
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST  # the actuators' damping, integrated implicitly
    model.opt.density = model.opt.viscosity = 0.0  # robosuite's air drag: half the step time, nothing measurable
    if not arm_collisions:
        for geom in range(model.ngeom):
            name = model.geom(geom).name
            if name.startswith("robot0_link") and name.endswith("_collision"):
                model.geom_contype[geom] = model.geom_conaffinity[geom] = 0
    draw_robot_with_collision_hulls(model, visual_colors=True)
    arm_joints = [model.joint(f"robot0_joint{i}") for i in range(1, 8)]
    for i, joint in enumerate(arm_joints, start=1):  # robosuite clips the controller's torques to the motors' range
        model.jnt_actfrclimited[joint.id] = 1
        model.jnt_actfrcrange[joint.id] = model.actuator_ctrlrange[model.actuator(f"robot0_torq_j{i}").id]
    return PushCenterScene(
        model=model,
        arm_dofs=np.array([j.dofadr[0] for j in arm_joints]),
        arm_qpos_addresses=np.array([j.qposadr[0] for j in arm_joints]),
        finger_actuators=np.array([model.actuator(f"gripper0_right_gripper_finger_joint{i}").id for i in (1, 2)]),
        object_qpos_addresses=np.array([model.joint(f"{o.name}_joint0").qposadr[0] for o in PUSH_CENTER_MULTI]),
        object_visual_geoms=np.array([model.geom(f"{o.name}_g0_vis").id for o in PUSH_CENTER_MULTI]),
        texture_material_ids=np.array([model.material(f"vp2_mat_{slot}").id for slot in range(len(TEXTURES))]),
        osc_actuators=np.array([model.actuator(name).id for name in OSC_ACTUATORS]),
        goal_mocap_id=int(model.body(OSC_GOAL_BODY).mocapid[0]),
        grip_site_id=model.site(GRIP_SITE).id,
    )
