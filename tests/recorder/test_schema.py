"""The dataset schema: a dataset's robot_type names the follower's arms, whichever recorder wrote it."""

from cdpr_gym.follower.standard import FOLLOWERS
from recorder.schema import PLUGIN_ROBOT, follower_of, robot_type


def test_robot_type_names_the_follower_and_the_follower_is_read_back_from_either_recorder():
    for follower in FOLLOWERS:
        assert follower_of(robot_type(follower)) == follower  # cdpr record
        assert follower_of(robot_type(follower, PLUGIN_ROBOT)) == follower  # lerobot-record through the plugin
    assert robot_type("seed") == "cdpr_bimanual_mujoco"
    assert robot_type("aloha", PLUGIN_ROBOT) == "cdpr_follower_sim_aloha"
    assert follower_of(None) == follower_of("so100_follower") == "seed"  # not ours: the env's default arms
