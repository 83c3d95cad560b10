"""Robots beyond Solo12: per-robot facts, simulated inertias, scaled configs, plans and trials."""

from __future__ import annotations

import numpy as np
import pytest

from robust_centroidal.robot import load_robot

#: The quadrupeds with shipped configs (Solo12 is the paper's reference robot).
ROBOTS = ("solo12", "solo8", "anymal", "go1", "go2", "a1")
#: Mass and inertia differences allowed between the simulated and the model bodies [kg], [kg m^2]:
#: the placeholder root links of ANYmal and Go1 carry a singular 1e-6 tensor that Bullet drops
#: (3e-6 kg m^2 on their base), A1's root without inertial gets MASSLESS_LINK_MASS = 1e-6 kg.
MASS_ATOL = 2e-6
INERTIA_ATOL = 5e-6


# ---------------------------------------------------------------- simulated inertias


def _bullet_composites(client, body, model) -> dict[int, tuple[float, np.ndarray, np.ndarray]]:
    """Mass, CoM [3] and inertia about the CoM [3, 3] (world) of the Bullet links of each
    Pinocchio joint (a link belongs to the joint of the Pinocchio frame of the same name)."""
    from robust_centroidal.sim.world import quat_to_matrix

    parts: dict[int, list[tuple[float, np.ndarray, np.ndarray]]] = {}

    def add(name: str, mass: float, pos, orn, diag) -> None:
        rot = quat_to_matrix(np.asarray(orn))
        joint = model.frames[model.getFrameId(name)].parentJoint
        parts.setdefault(joint, []).append((mass, np.asarray(pos), rot @ np.diag(diag) @ rot.T))

    pos, orn = client.getBasePositionAndOrientation(body)
    dyn = client.getDynamicsInfo(body, -1)
    add(client.getBodyInfo(body)[0].decode(), dyn[0], pos, orn, dyn[2])
    for link in range(client.getNumJoints(body)):
        state = client.getLinkState(body, link, computeForwardKinematics=1)
        dyn = client.getDynamicsInfo(body, link)
        add(client.getJointInfo(body, link)[12].decode(), dyn[0], state[0], state[1], dyn[2])
    out = {}
    for joint, items in parts.items():
        mass = sum(m for m, _, _ in items)
        com = sum(m * p for m, p, _ in items) / mass
        inertia = sum(
            inertia + m * (np.dot(p - com, p - com) * np.eye(3) - np.outer(p - com, p - com))
            for m, p, inertia in items
        )
        out[joint] = (mass, com, inertia)
    return out


@pytest.mark.integration
@pytest.mark.parametrize("name", ROBOTS)
def test_simulated_bodies_have_the_model_inertias(name):
    """Every Pinocchio body (base included) is simulated with its mass, CoM and inertia."""
    import pinocchio as pin

    from robust_centroidal.sim.rollout import _pin_joint_names
    from robust_centroidal.sim.world import connect, load_robot_body, reset_robot

    robot = load_robot(name)
    model = robot.model
    client = connect(robot.gravity)
    try:
        handles = load_robot_body(
            client,
            robot.urdf_path,
            _pin_joint_names(model),
            list(robot.feet),
            links_without_inertia=robot.links_without_inertia,
        )
        rng = np.random.default_rng(3)
        q = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
        q[:3] = rng.normal(size=3)
        reset_robot(client, handles, q, np.zeros(model.nv))
        simulated = _bullet_composites(client, handles.body, model)
    finally:
        client.disconnect()
    data = model.createData()
    pin.forwardKinematics(model, data, q)
    assert sorted(simulated) == list(range(1, model.njoints))
    for joint, (mass, com, inertia) in simulated.items():
        expected = data.oMi[joint].act(model.inertias[joint])
        what = f"{name} {model.names[joint]}"
        assert mass == pytest.approx(expected.mass, rel=1e-9, abs=MASS_ATOL), what
        np.testing.assert_allclose(com, expected.lever, atol=1e-9, err_msg=what)
        np.testing.assert_allclose(
            inertia, expected.inertia, rtol=1e-9, atol=INERTIA_ATOL, err_msg=what
        )
    total = sum(m for m, _, _ in simulated.values())
    assert total == pytest.approx(robot.mass, rel=1e-9, abs=MASS_ATOL)
