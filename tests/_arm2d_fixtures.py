"""Fixtures of the 2D task and renderer tests (tests/envs, tests/render): env factory with clean-up, scripted states,
hand-computed expectations. The root conftest.py loads this module as a plugin, so every test directory sees them.

Everything here is written from the authors' scene (geometry, camera) and their tolerance function,
not from flowrl's code, so that tests compare the env against an independent reading of the authors' code.
"""

import math
import types

import mujoco
import numpy as np
import pytest
import torch

from flowrl import keys
from flowrl.envs import make_env

UPPER_ARM = 0.1
"""body1 sits 0.1 m along link0."""
FOREARM = 0.11
"""The fingertip body sits 0.11 m along link1, so the reach is 0.21 m."""
FINGERTIP_Z, BALL_Z = 0.01, 0.02
"""World heights of the fingertip and ball body origins: the 1 cm gap of docs/fidelity.md ENV3."""
ENV_DT = 0.02
"""RK4 timestep 0.01 s times frame_skip 2."""
CAMERA_HEIGHT, CAMERA_FOVY_DEG = 0.6, 45.0
"""Camera ``fixed``: at (0, 0, 0.6), looking straight down, MuJoCo's default fovy."""


def effective_radius(radius_3d: float) -> float:
    """The planar radius equivalent to a 3-D distance threshold across the 1 cm height gap."""
    return math.sqrt(radius_3d ** 2 - (BALL_Z - FINGERTIP_Z) ** 2)


def shaping(distance: float) -> float:
    """tolerance(d, bounds=(0, 0.009), margin=0.3, 'cosine', value_at_margin=0) written out."""
    if distance <= 0.009:
        return 1.0
    normalised = (distance - 0.009) / 0.3
    return (1.0 + math.cos(math.pi * normalised)) / 2.0 if normalised < 1.0 else 0.0


def distance_3d(planar: float) -> float:
    return math.hypot(planar, BALL_Z - FINGERTIP_Z)


def fingertip_from_angles(q0: float, q1: float) -> np.ndarray:
    """Forward kinematics of the 2-link arm: the fingertip's world (x, y)."""
    return np.array([UPPER_ARM * math.cos(q0) + FOREARM * math.cos(q0 + q1),
                     UPPER_ARM * math.sin(q0) + FOREARM * math.sin(q0 + q1)])


def angles_for_fingertip(x: float, y: float, elbow: float = 1.0) -> tuple[float, float]:
    """Inverse kinematics (law of cosines); ``elbow`` = +1 or -1 picks the sign of joint1."""
    r2 = x * x + y * y
    c1 = (r2 - UPPER_ARM ** 2 - FOREARM ** 2) / (2 * UPPER_ARM * FOREARM)
    q1 = elbow * math.acos(max(-1.0, min(1.0, c1)))
    q0 = math.atan2(y, x) - math.atan2(FOREARM * math.sin(q1), UPPER_ARM + FOREARM * math.cos(q1))
    return q0, q1


def pinhole_projection(world: np.ndarray, size: int = 84) -> tuple[float, float]:
    """(column, row) in continuous pixel coordinates (pixel c spans [c, c+1)) of a world point.

    Camera at (0, 0, 0.6) looking down -z with image-right = +x and image-up = +y, so the
    focal length in pixels is f = (H/2) / tan(fovy/2) and the depth of a point is 0.6 - z.
    """
    f = (size / 2) / math.tan(math.radians(CAMERA_FOVY_DEG) / 2)
    depth = CAMERA_HEIGHT - world[2]
    return size / 2 + f * world[0] / depth, size / 2 - f * world[1] / depth


class Arm2dProbe:
    """Writes scripted states into one instance of a 2D task and reads what the env's physics holds."""

    def __init__(self, env):
        self.env, m = env, env.model
        self.q = [m.joint(n).qposadr[0] for n in ("joint0", "joint1", "target_x", "target_y")]
        self.v = [m.joint(n).dofadr[0] for n in ("joint0", "joint1", "target_x", "target_y")]
        self.fingertip_body, self.ball_body = m.body("fingertip").id, m.body("target").id

    def place(self, i: int, arm=(0.0, 0.0), ball=(0.0, 0.0), arm_velocity=(0.0, 0.0), ball_velocity=(0.0, 0.0)):
        """Sets arm angles, ball position and both velocities of instance ``i``, then runs mj_forward."""
        data = self.env.physics[i]
        data.qpos[self.q] = [*arm, *ball]
        data.qvel[self.v] = [*arm_velocity, *ball_velocity]
        mujoco.mj_forward(self.env.model, data)

    def place_ball_near_fingertip(self, i: int, arm, planar_offset: float, angle: float = 0.3,
                                  ball_velocity=(0.0, 0.0)) -> np.ndarray:
        """Poses the arm, then puts the ball ``planar_offset`` metres from the fingertip in the plane."""
        self.place(i, arm=arm)
        ball = self.fingertip(i)[:2] + planar_offset * np.array([math.cos(angle), math.sin(angle)])
        self.place(i, arm=arm, ball=ball, ball_velocity=ball_velocity)
        return ball

    def fingertip(self, i: int) -> np.ndarray:
        return self.env.physics[i].xpos[self.fingertip_body].copy()

    def ball_xpos(self, i: int) -> np.ndarray:
        """Where the renderer and the reward see the ball (body origin, not refreshed after a respawn)."""
        return self.env.physics[i].xpos[self.ball_body].copy()

    def ball_qpos(self, i: int) -> np.ndarray:
        return self.env.physics[i].qpos[self.q[2:]].copy()

    def ball_qvel(self, i: int) -> np.ndarray:
        return self.env.physics[i].qvel[self.v[2:]].copy()

    def arm_qpos(self, i: int) -> np.ndarray:
        return self.env.physics[i].qpos[self.q[:2]].copy()

    def arm_qvel(self, i: int) -> np.ndarray:
        return self.env.physics[i].qvel[self.v[:2]].copy()

    def planar_distance(self, i: int) -> float:
        return float(np.linalg.norm(self.fingertip(i)[:2] - self.ball_xpos(i)[:2]))


def step(env, td, actions):
    """One env step with the given ``[num_envs, 2]`` actions; returns the "next" tensordict."""
    td[keys.ACTION] = torch.as_tensor(np.asarray(actions), dtype=torch.float32).reshape(env.num_envs, 2)
    return env.step(td)["next"]


def tracking_actions(probe, num_envs: int, lead: float) -> np.ndarray:
    """A scripted arm: PD torques towards the inverse-kinematics pose that puts the fingertip where the ball will be.

    Reads the true ball state from the physics (it is a test script, not an agent) and leads the ball by ``lead``
    seconds, so that the fingertip spends part of an episode within the bonus radius and part outside. The goal is
    pulled into the reachable ring (2 cm to 20.5 cm from the base), and the shoulder's error is wrapped to a half turn.
    """
    actions = np.zeros((num_envs, 2))
    for i in range(num_envs):
        q, dq = probe.arm_qpos(i), probe.arm_qvel(i)
        goal = probe.ball_qpos(i) + lead * probe.ball_qvel(i)
        goal *= min(1.0, 0.205 / max(np.linalg.norm(goal), 1e-9))
        goal *= max(1.0, 0.02 / max(np.linalg.norm(goal), 1e-9))
        q0, q1 = angles_for_fingertip(*goal, elbow=1.0 if q[1] >= 0 else -1.0)
        error = np.array([(q0 - q[0] + math.pi) % (2 * math.pi) - math.pi, q1 - q[1]])
        actions[i] = np.clip(30.0 * error - dq, -1, 1)
    return actions


def scripted_episode(env, lead: float = 0.04) -> dict[str, np.ndarray]:
    """One full episode of every instance of ``env`` under ``tracking_actions``, as ``[steps, num_envs, ...]`` arrays.

    Per step: the planar fingertip-ball distance before the step (what the reward and score must be computed
    from), the action, the reward and score the env returned, the ball's position in the physics after the step and
    the position the observation reports.
    """
    probe, n = Arm2dProbe(env), env.num_envs
    td = env.reset()
    record = {name: [] for name in ("planar", "action", "reward", "score", "ball", "observed_ball")}
    for _ in range(env.MAX_STEPS):
        record["planar"].append([probe.planar_distance(i) for i in range(n)])
        action = tracking_actions(probe, n, lead)
        td = step(env, td, action)
        record["action"].append(action)
        record["reward"].append(td[keys.REWARD][:, 0].numpy())
        record["score"].append(td[keys.SCORE][:, 0].numpy())
        record["ball"].append(np.stack([probe.ball_qpos(i) for i in range(n)]))
        record["observed_ball"].append(td[keys.OBJECT_POSITION].numpy())
    return {name: np.array(values) for name, values in record.items()}


@pytest.fixture
def make():
    """``make(task, **kwargs)`` builds an env through the registry and closes it after the test."""
    built = []

    def _make(task, **kwargs):
        env = make_env(task, **kwargs)
        built.append(env)
        return env

    yield _make
    for env in built:
        env.close()


def ball_mask(frame: np.ndarray) -> np.ndarray:
    """Pixels of the ball's hue in an ``[H, W, 3]`` frame: red clearly above green and blue.

    The lit ball is about (158, 70, 70) at its centre and (50, 11, 11) at its rim; the walls and the arm
    root (0.9, 0.4, 0.6) render pink, with blue above half of red, so "red > 2 x max(green, blue)" and
    "red > 30" separates them from the ball.
    """
    r, g, b = (frame[..., c].astype(int) for c in range(3))
    return (r > 30) & (r > 2 * np.maximum(g, b))


def fingertip_mask(frame: np.ndarray) -> np.ndarray:
    """Pixels of the fingertip's hue (0, 0.8, 0.6): green above red and above blue.

    The links (0, 0.4, 0.6) have blue above green, the walls red above green, the gradient sky blue above
    green, so "green > red + 30 and green > blue + 10" keeps only the fingertip.
    """
    r, g, b = (frame[..., c].astype(int) for c in range(3))
    return (g > r + 30) & (g > b + 10)


def centroid(mask: np.ndarray) -> tuple[float, float]:
    """(column, row) of a mask's centroid in continuous pixel coordinates (pixel centres at +0.5)."""
    rows, cols = np.nonzero(mask)
    return cols.mean() + 0.5, rows.mean() + 0.5


def frame_of(td, i: int, key=keys.PIXELS) -> np.ndarray:
    """Instance ``i``'s image as ``[H, W, 3]`` uint8 (the env emits channels-first)."""
    return td[key][i].permute(1, 2, 0).numpy()


@pytest.fixture(scope="session")
def arm2d():
    """The helpers above as one namespace (test modules take fixtures, they do not import this module)."""
    return types.SimpleNamespace(
        ENV_DT=ENV_DT, UPPER_ARM=UPPER_ARM, FOREARM=FOREARM, FINGERTIP_Z=FINGERTIP_Z, BALL_Z=BALL_Z,
        CAMERA_HEIGHT=CAMERA_HEIGHT, CAMERA_FOVY_DEG=CAMERA_FOVY_DEG,
        effective_radius=effective_radius, shaping=shaping, distance_3d=distance_3d,
        fingertip_from_angles=fingertip_from_angles, angles_for_fingertip=angles_for_fingertip,
        pinhole_projection=pinhole_projection, Probe=Arm2dProbe, step=step, tracking_actions=tracking_actions,
        scripted_episode=scripted_episode, ball_mask=ball_mask,
        fingertip_mask=fingertip_mask, centroid=centroid, frame_of=frame_of)
