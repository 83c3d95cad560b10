import pybullet
import pytest

from robust_centroidal.robot.model import load_robot


@pytest.mark.parametrize("name", ["anymal", pytest.param("go1", marks=pytest.mark.slow), "a1"])
def test_foot_radius_is_the_collision_sphere_bullet_simulates(name):
    """Go1's and A1's foot links have a visual sphere of 1 cm before the collision sphere of
    2 cm that PyBullet (and the floor placement) uses."""
    robot = load_robot(name)
    client = pybullet.connect(pybullet.DIRECT)
    try:
        body = pybullet.loadURDF(robot.urdf_path, physicsClientId=client)
        links = {
            pybullet.getJointInfo(body, j, physicsClientId=client)[12].decode(): j
            for j in range(pybullet.getNumJoints(body, physicsClientId=client))
        }
        shapes = pybullet.getCollisionShapeData(body, links[robot.feet[0]], physicsClientId=client)
    finally:
        pybullet.disconnect(client)
    spheres = [s[3][0] for s in shapes if s[2] == pybullet.GEOM_SPHERE]
    assert spheres and robot.foot_radius == pytest.approx(spheres[0], abs=1e-9)
