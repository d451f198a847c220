"""What each task declares about its scene's invariances names only what the task has."""

from __future__ import annotations

from cdpr_gym.envs.tasks import TASKS


def test_shift_declarations_name_the_tasks_own_objects_and_world_axes():
    for task in TASKS.values():
        assert set(task.shift_axes) <= {"x", "y"}, task.name
        for group in task.shift_together:
            assert len(group) >= 2 and set(group) <= set(task.objects), task.name
            assert task.shift_axes, task.name  # moving together means nothing without a shift
    assert TASKS["pen_uncap"].shift_together == (("pen_barrel", "pen_cap"),)  # the cap rides on the barrel
    assert TASKS["tube_sorting"].shift_axes == ("x", "y") and not TASKS["tube_sorting"].zones  # the rack is fixed
